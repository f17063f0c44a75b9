# The potential agent with a two-zone expected-cost lookahead over the same posterior (no RL,
# no privileged input; loat_graph/baselines/potential.py).
_target_: loat_graph.baselines.potential.PotentialAgent
settings:
  _target_: loat_graph.graph.ZoneSettings
  n_zones: 8
  map_prior: landmarks
  method: position
  seed: 0
look_around: false
model: null            # null: the shipped loat_graph/data/potential/potential.pt
search_cost: 10.0      # actions added to each zone's walk
lookahead: 1          # two-zone expected-cost lookahead
failure_cost: 40.0
