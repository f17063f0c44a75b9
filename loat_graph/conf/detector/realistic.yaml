# A learned detector's errors (docs/detectors.md): misses by distance and apparent size,
# look-alike confusions, clutter and position noise, keyed by episode seed and pose. The noise
# parameters are loat_graph.sim.detector.NoiseModel's defaults; the geometry is the protocol's.
_target_: loat_graph.sim.visibility.DetectorConfig
noise:
  _target_: loat_graph.sim.detector.NoiseModel
