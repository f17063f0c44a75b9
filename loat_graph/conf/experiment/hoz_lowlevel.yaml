# @package _global_
# HOZ's own low-level design (Zhang et al. 2021): SAVN's inputs plus the sub-goal zone, the next
# zone on the Dijkstra path in the room-type prior graph from the agent's zone to the target's
# most likely zone, recomputed every step. Trained as conf/experiment/savn.yaml (PPO over
# BatchGridNav, the sub-goal inputs batched; algo=a2c or algo=a3c as there).
defaults:
  - override /method: lowlevel
  - override /algo: ppo
lowlevel:
  subgoal: true
algo:
  rollout: 20              # low-level actions per update and episode
  total_decisions: 1000000 # low-level actions
eval_every: 250000         # actions between validation runs
checkpoint_every: 250000
