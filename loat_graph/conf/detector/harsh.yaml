# A weak detector (docs/detectors.md): recall 0.85, half the reports of small things lost at
# twice realistic's apparent size, 2.5 times the confusions, 5 times the clutter, wider position
# noise. Other settings as realistic (loat_graph.sim.detector.NoiseModel).
defaults:
  - realistic
  - _self_
noise:
  recall: 0.85
  half_size_deg: 8.0
  distance_drop: 0.5
  look_alike_rate: 0.25
  clutter_rate: 1.0e-3
  position_sigma: 0.1
  position_sigma_per_m: 0.15
