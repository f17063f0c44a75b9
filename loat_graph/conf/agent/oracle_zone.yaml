# Zone level, privileged reference: knows where the target is visible from and chooses zones
# (looking `depth` decisions ahead) to see it with the fewest low-level actions.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.OracleZoneAgent
look_around: false
depth: 2
