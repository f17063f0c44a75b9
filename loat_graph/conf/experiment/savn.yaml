# @package _global_
# SAVN's non-adaptive A3C (Wortsman et al. 2019) on detector outputs: detections, target text
# embedding and previous action through an LSTM to the six actions (strict Done).
defaults:
  - override /method: lowlevel
  - override /algo: a3c        # the low-level worker is asynchronous A3C
lowlevel:
  subgoal: false
  hidden: 128
algo:
  rollout: 20              # low-level actions per update (SAVN: num_steps 50 per episode chunk)
  lr: 1.0e-4               # SAVN/HOZ
  total_decisions: 5000000 # low-level actions
eval_every: 50000          # actions between validation runs
checkpoint_every: 20000
