# The rule a policy with model.rule_prior starts from (no RL, no privileged input): the pose
# model's zone belief (as agent=potential_pose), updated by Bayes' rule on the share of each
# zone's cells the episode has reached, per expected action cost, over every valid zone
# (loat_graph.policy.model.searched_belief_score; its untrained residual policy acts the same).
defaults:
  - /zone_graph@settings: policy   # conf/zone_graph/policy.yaml, shared with loat-train
  - /schema/agent@_here_: PotentialAgent
  - _self_
belief: pose_model
search_update: true
