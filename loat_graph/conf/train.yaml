# loat-train: train a zone-subgoal policy with A3C.
#   loat-train experiment=hoz                    # HOZ (no affinity)
#   loat-train experiment=loat_stage1 && loat-train experiment=loat_stage2
#   loat-train experiment=hoz debug=tiny         # under a minute
#   loat-train experiment=hoz resume=true        # continue a stopped run
#   loat-train experiment=hoz algo.backend=ray algo.ray_address=auto
# Every setting below the defaults list is a field of loat_graph.a3c.config.RunConfig (its docstring
# says what each does), with the field's default (conf/schema.py, `/schema: train`); this file sets
# only what differs. `loat-train --cfg job` prints them all.
defaults:
  - /schema@_here_: train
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
scenes: null            # a scene file (null or ithor: the data folder's, docs/scenes.md); wins over LOAT_GRAPH_DATA
graphs: null            # a loat-build-graphs out= folder built with the `zones` below (docs/graphs.md)

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
