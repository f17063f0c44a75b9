# The protocol's detector: exact, no occlusion. Noise and occlusion are options.
_target_: loat_graph.sim.visibility.DetectorConfig
max_distance: 1.5
hfov: 90.0
vfov: 90.0
camera_height: 1.5
occlusion: false
miss_prob: 0.0
false_positive_prob: 0.0
