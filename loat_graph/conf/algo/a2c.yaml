# A2C: synchronous, batched (loat_graph.a3c.config.A2CConfig; its fields and defaults are the
# settings). Each of `workers` processes steps `envs_per_worker` zone episodes in lockstep
# (VecZoneEnv); gradients are averaged across them. gamma is per low-level action: a decision of
# k actions is discounted by gamma^k. `loat-train algo=a2c --cfg job` lists them.
defaults:
  - /schema/algo@_here_: a2c
  - _self_
