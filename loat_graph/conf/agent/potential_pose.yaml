# The supervised potential agent with the pose model's zone belief (no RL, no privileged input):
# p_k is zone k's target prior under target_prior=pose_model, the mean over its poses of the
# pose model's probability of seeing the target from the landmarks the map records there
# (loat_graph/baselines/pose_belief.py); zones by probability per expected action cost as
# agent=potential. The reference with the same information as a policy trained with
# target_prior=pose_model.
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: PotentialAgent
  - _self_
belief: pose_model
failure_cost: 40.0
