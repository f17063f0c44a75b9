# The potential agent with a two-zone expected-cost lookahead over the same posterior (no RL,
# no privileged input; loat_graph/baselines/potential.py).
# Settings: PotentialAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: PotentialAgent
  - _self_
search_cost: 100.0     # chosen on val with failure_cost (SPL 0.600; 0.584-0.586 at 30 with H 40-100)
lookahead: 1          # two-zone expected-cost lookahead
