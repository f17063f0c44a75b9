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

#: The zone policies' settings beyond ``--algo``'s defaults (scripts/study.py's ``--zone-set``
#: default, scripts/kernel_sensitivity.py's runs), chosen on val (docs/training.md):
#: PPO's 2 passes over each rollout instead of 4 ("Fourth sweep": no late decline, half the
#: update), the pose model's zone belief as the target prior ("Seventh sweep": +0.02-0.03
#: val SPL on every seed), and walks that end at the pose model's best pose of a zone on 16 zones
#: ("Ninth sweep": HOZ's val best 0.715 / 0.717 / 0.707 against 0.682 / 0.690 / 0.683 with 8
#: zones and anchor walks), and a trunk that does not read the target's text embedding
#: ("Thirteenth sweep": on the val episodes of 12 held-out classes, +0.028 [-0.007, +0.077] SPL
#: over HOZ's trunk, level on trained classes), and a trunk 32 wide with PPO's update in one
#: minibatch ("Seventeenth sweep": val best 0.712 / 0.707 / 0.703 against 0.710 / 0.719 / 0.714
#: at width 64 with 4 minibatches, 2M decisions in 147-165 s of training against 383-468 s).
#: The training-free zone agents get the walk goal and the zones as well.
ZONE_SETTINGS = (
    "algo.epochs=2",
    "algo.minibatches=1",
    "target_prior=pose_model",
    "walk_goal=pose_model",
    "zones.n_zones=16",
    "model.target_blind=true",
    "model.hidden=32",
)


def training_free_agent(
    name: str, zones: tuple[str, ...] | list[str] = (), walk_goal: str = "anchor"
):  # noqa: ANN201 - an Agent
    """The ``loat-eval agent=NAME`` agent (``conf/agent``). A zone agent (one with zone-graph
    settings) is built on the zone settings ``zones`` (``ZoneSettings`` KEY=VALUE strings, the
    trainer's ``zones.*``, e.g. ``n_zones=16``) and walks to ``walk_goal``'s goals, so that rules
    and zone policies read the same graphs and walk alike; any other agent is built as it is.
    The one place the study and ``scripts/val_references.py`` build their rules."""
    from hydra.utils import instantiate

    from loat_graph.conf.schema import compose
    from loat_graph.policy.agent import ZoneAgent

    cfg = compose("eval", [f"agent={name}"])
    if "settings" in cfg.agent:
        cfg = compose("eval", [f"agent={name}", *(f"agent.settings.{z}" for z in zones)])
    agent = instantiate(cfg.agent)
    if isinstance(agent, ZoneAgent):
        agent.walk_goal = walk_goal
    return agent
