# Zone level: uniform over the valid zones at every decision (same zone graphs as training).
_target_: loat_graph.baselines.zone_agents.RandomZoneAgent
settings:
  _target_: loat_graph.graph.ZoneSettings
  n_zones: 8
  map_prior: landmarks
  method: position
  seed: 0
look_around: false
