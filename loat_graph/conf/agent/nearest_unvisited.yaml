# Zone level: the nearest anchor not visited yet, then local searches (frontier-style).
_target_: loat_graph.baselines.zone_agents.NearestUnvisitedAgent
settings:
  _target_: loat_graph.graph.ZoneSettings
  n_zones: 8
  map_prior: landmarks
  method: position
  seed: 0
look_around: false
