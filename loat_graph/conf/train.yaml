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
  - zone_graph@zones: policy   # how zone graphs are built (conf/zone_graph/, shared with the zone agents)
  - algo: a3c
  - suite: hoz22       # conf/suite/, a YAML file (suite=/path/x.yaml), or a name on hydra.searchpath
  - detector: exact   # training and validation episodes: exact | realistic | harsh (any algo)
  - experiment: null
  - debug: null
  - override hydra/job_logging: stdout   # no <job>.log file in the working directory

name: ${hydra:runtime.choices.experiment}
out_dir: runs/${name}
seed: 0
scenes: null            # a scene file (null or ithor: the data folder's, docs/scenes.md); wins over LOAT_GRAPH_DATA
graphs: null            # a loat-build-graphs out= folder built with the `zones` below (docs/graphs.md)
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
