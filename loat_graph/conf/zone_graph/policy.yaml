# The zone graphs of the zone policies and every zone agent (loat_graph.graph.ZoneSettings): one
# config for training (`zones`), evaluation and the agents (`agent.settings`); loat-build-graphs
# builds the same graphs with its defaults (conf/build_graphs.yaml, conf/graph/position.yaml).
_target_: loat_graph.graph.ZoneSettings
n_zones: 8
map_prior: landmarks
method: position
seed: 0
