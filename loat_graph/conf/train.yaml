# loat-train: train a zone-subgoal policy with A3C.
#   loat-train experiment=hoz                    # HOZ (no affinity)
#   loat-train experiment=loat_stage1 && loat-train experiment=loat_stage2
#   loat-train experiment=hoz debug=tiny         # under a minute
#   loat-train experiment=hoz resume=true        # continue a stopped run
#   loat-train experiment=hoz algo.backend=ray algo.ray_address=auto
defaults:
  - _self_
  - method: zone
  - model: hoz
  - algo: a3c
  - suite: hoz22
  - detector: exact   # the training episodes' detector: exact | realistic | harsh (algo=a3c)
  - experiment: null
  - debug: null
  - override hydra/job_logging: stdout   # no <job>.log file in the working directory

name: ${hydra:runtime.choices.experiment}
out_dir: runs/${name}
seed: 0
# How zone graphs are built (loat_graph.graph.ZoneSettings).
zones:
  _target_: loat_graph.graph.ZoneSettings
  n_zones: 8
  map_prior: landmarks
  method: position
  seed: 0
lowlevel:               # low-level learned baselines (method=lowlevel)
  subgoal: false        # true: HOZ's own design (prior-graph sub-goal zone as a feature)
  hidden: 128
look_around: false
use_prior: true
init_checkpoint: null
train_only_fusion: false
eval_every: 5000        # decisions between validation runs (val split only)
val_suites: null        # suites whose val episodes select checkpoints (null: the training suite)
val_episodes: 200       # N of them, spread evenly over the lists (every room type keeps its share)
checkpoint_every: 2000  # decisions between checkpoints of the latest state
log_every_episodes: 20
resume: false
progress: true

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
