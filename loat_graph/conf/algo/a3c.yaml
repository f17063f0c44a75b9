# A3C, HOZ's algorithm: asynchronous workers, shared Adam (loat_graph.a3c.config.A3CConfig; its
# fields and defaults, HOZ's, are the settings: algo.lr=..., algo.backend=single|local|ray,
# algo.ray_address=auto|host:port). `loat-train algo=a3c --cfg job` lists them.
defaults:
  - /schema/algo@_here_: a3c
  - _self_
