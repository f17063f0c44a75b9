# @package _global_
# The zone-subgoal policy (GNN + LSTM over the zone graph; the grid controller walks).
method: zone               # registered name (loat_graph.a3c.registry.METHODS)
