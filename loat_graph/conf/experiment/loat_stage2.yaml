# @package _global_
# LOAT stage 2: start from stage 1, freeze it, add generalized affinities and train only the
# fusion layers (gamma).
model:
  affinity: loat
init_checkpoint: runs/loat_stage1/best.pt
train_only_fusion: true
algo:
  lr: 3.0e-4
  total_decisions: 20000
