# @package _global_
# LOAT stage 1: train the policy with experiential affinities.
model:
  affinity: ea
