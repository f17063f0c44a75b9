# Follows a shortest path and issues Done where the target is visible: SR = SPL = 1 by construction.
_target_: loat_graph.eval.agents.OracleAgent
