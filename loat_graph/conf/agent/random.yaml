# Uniform over the six actions, Done included (SAVN's strict Done).
# Settings: RandomAgent's keywords with their defaults (conf/schema.py); set here: what differs.
defaults:
  - /schema/agent@_here_: RandomAgent
  - _self_
