# @package _global_
# HOZ + experiential affinities only (gamma fixed at 0).
model:
  affinity: ea
