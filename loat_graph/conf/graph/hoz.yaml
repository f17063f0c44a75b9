# HOZ's zones: k-means on the presence vectors of single poses with HOZ's distance
# ||x - c|| + 1 / (x.c + 0.1). Zones are view clusters; a cell's poses may span several zones
# (loat_graph.graph.ZoneSettings; obs_weight is unused by hoz).
defaults:
  - /schema/zone_graph@_here_: settings
  - _self_
n_zones: ${zones}
map_prior: ${map_prior}
method: hoz
seed: ${seed}
