"""The study's methods by kind, in the order tables list them (one list for the study, its
report, the robustness table and the val references)."""

from __future__ import annotations

#: Training-free zone agents (conf/agent), privileged ones excluded.
ZONE_RULES = (
    "random_zone",
    "nearest_unvisited",
    "llm_greedy",
    "llm_greedy_weighted",
    "potential",
    "potential_lookahead",
    "potential_pose",
    "potential_searched",
)
#: Learned low-level baselines (one action per decision).
LOW_LEVEL = ("savn", "hoz_lowlevel")
#: Learned zone-subgoal policies (HOZ and its affinity variants).
LEARNED_ZONE = ("hoz", "hoz_ea", "hoz_ga", "loat")
#: Every method of the study's tables, in their order.
ORDER = ("random", *ZONE_RULES, *LOW_LEVEL, *LEARNED_ZONE, "oracle_zone", "oracle")
