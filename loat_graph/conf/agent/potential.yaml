# PONI-style supervised potential (no RL, no privileged input): zones by predicted probability of
# seeing the target per expected action cost (loat_graph/baselines/potential.py).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.potential.PotentialAgent
look_around: false
model: null            # null: the shipped loat_graph/data/potential/potential.pt
search_cost: 1000.0    # actions added to each zone's walk: 1000 ranks by probability first (val: SPL 0.609; 0.575 at 10, 0.586 at 30, 0.600 at 100)
lookahead: 0
failure_cost: 40.0
