# @package _global_
# Low-level learned baselines: one of the six actions per step (SAVN's A3C; HOZ's own design
# with lowlevel.subgoal=true). The policy drives the GridNavEnv itself; no grid controller.
method: lowlevel           # registered name (loat_graph.a3c.registry.METHODS)
