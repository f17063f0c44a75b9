# A learned detector's errors (docs/detectors.md): misses by distance and apparent size,
# look-alike confusions, clutter and position noise, keyed by episode seed and pose. The noise
# parameters are loat_graph.sim.detector.NoiseModel's defaults (detector.noise.recall=0.9, ...);
# the geometry is the protocol's.
defaults:
  - exact
  - /schema/detector@noise: noise
  - _self_
