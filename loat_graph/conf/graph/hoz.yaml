# HOZ's zones: k-means on the presence vectors of single poses with HOZ's distance
# ||x - c|| + 1 / (x.c + 0.1). Zones are view clusters; a cell's poses may span several zones.
_target_: loat_graph.graph.ZoneSettings
n_zones: ${zones}
map_prior: ${map_prior}
method: hoz
seed: ${seed}
categories: null
obs_weight: 1.0       # unused by hoz
