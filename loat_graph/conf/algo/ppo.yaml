# PPO over the same batched rollouts (loat_graph.a3c.config.PPOConfig, recurrent as cleanrl's
# ppo_atari_lstm; its fields and defaults are the settings): `epochs` passes over each rollout in
# `minibatches` minibatches of episodes. `loat-train algo=ppo --cfg job` lists them.
defaults:
  - /schema/algo@_here_: ppo
  - _self_
