# Zone level: the nearest anchor not visited yet, then local searches (frontier-style).
defaults:
  - /zones@settings: policy   # conf/zones/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.NearestUnvisitedAgent
look_around: false
