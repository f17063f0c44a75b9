"""The zone-subgoal policy: the zone-level environment, the GNN + LSTM actor-critic, agents."""
