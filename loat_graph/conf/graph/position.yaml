# Position-aware zones (ZoneSettings.method's default, position): k-means on cell position and view, made
# contiguous, so every zone is a place the controller can walk to (loat_graph.graph.ZoneSettings:
# graph.categories restricts what the mapping run records, graph.obs_weight is the metres one
# unit of view-frequency difference weighs against position).
defaults:
  - /schema/zone_graph@_here_: settings
  - _self_
n_zones: ${zones}
map_prior: ${map_prior}
seed: ${seed}
