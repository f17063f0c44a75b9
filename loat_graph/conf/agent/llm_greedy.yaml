# Zone level, no learning (ESC / L3MVN style): the unvisited zone whose objects the LLM relevance
# table rates most relevant to the target (generalized affinities, LOAT eq. 3), then local searches.
# Settings: LLMGreedyAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: LLMGreedyAgent
  - _self_
