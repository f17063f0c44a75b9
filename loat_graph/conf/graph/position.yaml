# Position-aware zones (default for the policy): k-means on cell position and view, made
# contiguous, so every zone is a place the controller can walk to.
_target_: loat_graph.graph.ZoneSettings
n_zones: ${zones}
map_prior: ${map_prior}
method: position
seed: ${seed}
categories: null      # restrict what the mapping run records (default: all the map prior allows)
obs_weight: 1.0       # metres one unit of view-frequency difference weighs against position
