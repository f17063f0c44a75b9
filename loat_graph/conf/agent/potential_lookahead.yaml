# The potential agent with a two-zone expected-cost lookahead over the same posterior (no RL,
# no privileged input; loat_graph/baselines/potential.py).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.potential.PotentialAgent
look_around: false
model: null            # null: the shipped loat_graph/data/potential/potential.pt
search_cost: 100.0     # chosen on val with failure_cost (SPL 0.600; 0.584-0.586 at 30 with H 40-100)
lookahead: 1          # two-zone expected-cost lookahead
failure_cost: 200.0
