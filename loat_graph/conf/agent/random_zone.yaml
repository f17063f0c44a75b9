# Zone level: uniform over the valid zones at every decision (same zone graphs as training).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.RandomZoneAgent
look_around: false
