# @package _global_
# HOZ + generalized (LLM) affinities only (gamma fixed at 1).
model:
  affinity: ga
