# Uniform over the six actions, Done included (SAVN's strict Done).
_target_: loat_graph.eval.agents.RandomAgent
