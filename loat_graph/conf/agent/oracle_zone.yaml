# Zone level, privileged reference: knows where the target is visible from and chooses zones
# (looking `depth` decisions ahead) to see it with the fewest low-level actions.
_target_: loat_graph.baselines.zone_agents.OracleZoneAgent
settings:
  _target_: loat_graph.graph.ZoneSettings
  n_zones: 8
  map_prior: landmarks
  method: position
  seed: 0
look_around: false
depth: 2
