# Follows a shortest path and issues Done where the target is visible: SR = SPL = 1 by construction.
# Settings: OracleAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /schema/agent@_here_: OracleAgent
  - _self_
