# PONI-style supervised potential (no RL, no privileged input): zones by predicted probability of
# seeing the target per expected action cost (loat_graph/baselines/potential.py).
# Settings: PotentialAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: PotentialAgent
  - _self_
# search_cost keeps its default, 1000 actions added to each zone's walk, which ranks by probability
# first (val: SPL 0.609; 0.575 at 10, 0.586 at 30, 0.600 at 100).
failure_cost: 40.0
