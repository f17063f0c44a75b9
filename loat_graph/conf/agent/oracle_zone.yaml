# Zone level, privileged reference: knows where the target is visible from and chooses zones
# (looking `depth` decisions ahead) to see it with the fewest low-level actions.
# Settings: OracleZoneAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: OracleZoneAgent
  - _self_
