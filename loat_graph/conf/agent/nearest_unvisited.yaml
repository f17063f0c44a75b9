# Zone level: the nearest anchor not visited yet, then local searches (frontier-style).
# Settings: NearestUnvisitedAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: NearestUnvisitedAgent
  - _self_
