# Zone level: the nearest anchor not visited yet, then local searches (frontier-style).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.NearestUnvisitedAgent
look_around: false
