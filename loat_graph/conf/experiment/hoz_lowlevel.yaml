# @package _global_
# HOZ's own low-level design (Zhang et al. 2021): SAVN's inputs plus the sub-goal zone, the next
# zone on the Dijkstra path in the room-type prior graph from the agent's zone to the target's
# most likely zone, recomputed every step.
defaults:
  - override /method: lowlevel
  - override /algo: a3c        # the low-level worker is asynchronous A3C
lowlevel:
  subgoal: true
  hidden: 128
use_prior: true
algo:
  rollout: 20
  lr: 1.0e-4
  total_decisions: 5000000
eval_every: 50000
checkpoint_every: 20000
