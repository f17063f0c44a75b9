# loat-eval: run an agent over committed episodes (or a user's file) and print the table.
#   loat-eval agent=random suite=hoz22 split=test output=results.json
#   loat-eval agent=oracle episodes=my_episodes.json.gz
#   loat-eval checkpoint=runs/hoz/best.pt suite=small split=test
defaults:
  - agent: random
  - suite: hoz22      # hoz22 | small | study (conf/suite/), a YAML file, or a name on hydra.searchpath
  - detector: exact
  # re-perception for zone agents (loat_graph.sim.detector_confirm.Reperception's fields, off by
  # default: Done at the first report); reperception.confirm_views=2 turns it on (docs/detectors.md)
  - /schema@reperception: reperception
  - _self_
  - override hydra/job_logging: stdout   # no <job>.log file in the working directory

split: test           # val | test
episodes: null        # path to an episode file; overrides suite/split
checkpoint: null      # a trained policy checkpoint; overrides agent
scenes: null          # a scene file (null or ithor: the data folder's, docs/scenes.md); wins over LOAT_GRAPH_DATA
graphs: null          # a loat-build-graphs out= folder to read zone graphs from (docs/graphs.md)
long_only: false      # evaluate only episodes with shortest path >= 5
walk_goal: null       # anchor | pose_model | pose_model_ties | near | near_best: where zone agents' walks end (null: the agent's own; docs/training.md)
limit: null           # first N episodes (quick looks)
seed: 0
n_boot: 1000          # bootstrap resamples for the 95% intervals (0: none)
output: null          # JSON file for the summary and per-episode results
progress: true
numerics: native      # native | portable: the CPU kernels of the agent's arithmetic (loat_graph.numerics, docs/training.md)

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
