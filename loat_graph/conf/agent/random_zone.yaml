# Zone level: uniform over the valid zones at every decision (same zone graphs as training).
# Settings: RandomZoneAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: RandomZoneAgent
  - _self_
