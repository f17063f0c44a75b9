# The zone-subgoal policy (loat_graph.policy.build.PolicyConfig; its fields and defaults are the
# settings): model.affinity=none|ea|ga|loat, model.hidden, model.text_model (the embedding cache
# must match; the paper used paraphrase-MiniLM-L6-v2), model.relevance_table (null: the shipped
# data/relevance table), ...
defaults:
  - /schema/model@_here_: policy
  - _self_
