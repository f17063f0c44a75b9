# The zone-subgoal policy (loat_graph.policy.build.PolicyConfig); affinity: none | ea | ga | loat.
_target_: loat_graph.policy.build.PolicyConfig
affinity: none
hidden: 64
key_dim: 64
gnn_layers: 2
text_model: all-MiniLM-L6-v2   # the embedding cache must match; the paper used paraphrase-MiniLM-L6-v2
relevance_table: null          # null: data/relevance/ithor-relevance-v1.json
fallback_threshold: 0.5
