# llm_greedy with score=weighted: a zone's A_G weighted by how often its poses see each object
# (picked on small val over mean and sum; see zone_relevance_scores).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.LLMGreedyAgent
look_around: false
relevance_table: null     # null: the shipped data/relevance table
fallback_threshold: 0.5   # embedding similarity for pairs the table does not cover
target_first: true        # zones that record the target itself come first
score: weighted          # chosen on small val: SPL 57.1 vs 51.7 (mean), 55.0 (sum)
