# Zone level, no learning (ESC / L3MVN style): the unvisited zone whose objects the LLM relevance
# table rates most relevant to the target (generalized affinities, LOAT eq. 3), then local searches.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - _self_
_target_: loat_graph.baselines.zone_agents.LLMGreedyAgent
look_around: false
relevance_table: null     # null: the shipped data/relevance table
fallback_threshold: 0.5   # embedding similarity for pairs the table does not cover
target_first: true        # zones that record the target itself come first
score: mean              # mean | sum | weighted A_G over the zone objects (zone_relevance_scores)
