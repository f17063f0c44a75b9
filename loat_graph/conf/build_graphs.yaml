# loat-build-graphs: zone graphs of every scene, room-type priors and a summary (docs/graphs.md).
#   loat-build-graphs scenes=ithor map_prior=landmarks zones=8 out=graphs
#   loat-build-graphs graph=hoz map_prior=full out=graphs_hoz plot=true
#   loat-build-graphs scenes=my_scenes.json.gz out=my_graphs
defaults:
  - graph: position   # position | hoz (conf/graph/)
  - _self_
  - override hydra/job_logging: stdout   # no <job>.log file in the working directory

scenes: ithor         # ithor (the data folder's scene file) or the path of a scene file; wins over LOAT_GRAPH_DATA
names: null           # a list of scene names (default: all)
split: null           # train | val | test (default: all)
room_type: null
map_prior: landmarks  # landmarks | none | full
zones: 8
seed: 0
out: graphs           # output folder: graphs/<scene>.json|.pt, priors.json, summary.json
plot: false           # also draw plots/<scene>.png
prior_matching: mean  # mean | chain (HOZ)
progress: true

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
