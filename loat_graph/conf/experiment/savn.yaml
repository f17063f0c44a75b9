# @package _global_
# SAVN's non-adaptive actor-critic (Wortsman et al. 2019) on detector outputs: detections, target
# text embedding and previous action through an LSTM to the six actions (strict Done).
# Trained with PPO over BatchGridNav (batched, synchronous; `algo=a2c` the same loop with A2C's
# loss; `algo=a3c` SAVN's asynchronous A3C, lr 1e-4 from conf/algo/a3c.yaml). The budget and
# eval_every count low-level actions. docs/training.md, "The low-level baselines".
defaults:
  - override /method: lowlevel
  - override /algo: ppo
algo:
  rollout: 20              # low-level actions per update and episode (SAVN: num_steps 50)
  total_decisions: 1000000 # low-level actions
eval_every: 250000         # actions between validation runs
checkpoint_every: 250000
