# llm_greedy with score=weighted: a zone's A_G weighted by how often its poses see each object
# (picked on small val over mean and sum; see zone_relevance_scores).
# Settings: LLMGreedyAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: LLMGreedyAgent
  - _self_
score: weighted          # chosen on small val: SPL 57.1 vs 51.7 (mean), 55.0 (sum)
