# @package _global_
# The zone-subgoal policy (GNN + LSTM over the zone graph; the grid controller walks).
method: loat_graph.a3c.zone_method.ZoneMethod
