# The protocol's detector: exact, no occlusion (loat_graph.sim.visibility.DetectorConfig; its
# fields and defaults are the settings). Noise and occlusion are options.
defaults:
  - /schema/detector@_here_: detector
  - _self_
