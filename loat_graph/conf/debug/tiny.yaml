# @package _global_
# A run that finishes in under a minute (checks the whole pipeline, learns little).
algo:
  total_decisions: 1500
  workers: 2
eval_every: 1000
checkpoint_every: 500
val_episodes: 24
log_every_episodes: 5
out_dir: runs/${name}-tiny
