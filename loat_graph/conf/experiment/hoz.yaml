# @package _global_
# HOZ: the zone-subgoal policy without affinities.
model:
  affinity: none
