# The zone graphs of the zone policies and every zone agent (loat_graph.graph.ZoneSettings; its
# fields and defaults are the settings): one config for training (`zones`), evaluation and the
# agents (`agent.settings`); loat-build-graphs builds the same graphs with its defaults
# (conf/build_graphs.yaml, conf/graph/position.yaml).
defaults:
  - /schema/zone_graph@_here_: settings
  - _self_
