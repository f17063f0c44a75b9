#!/usr/bin/env python
"""How good must an agent's belief about where the target lies be, for a zone agent to reach a
given SPL? An analysis with privileged input, never an agent to compare: it says how far the
non-privileged inputs are from what the issue's goals need.

The supervised potential agent (``agent=potential``: zones by predicted probability of seeing
the target, its shipped model reading only ``ZoneObs``) is run with its probabilities blended
with the ground truth of the room,

    p_k = (1 - w) * p_model_k + w * y_k,    y_k = 1 when some pose of zone k sees the target

(``ZoneGraph.full_features``), for a list of weights w. w = 0 is the potential agent itself; w = 1
knows which zones see the target but not from where, and walks and searches as every zone agent
does. For each w: the AUC of the first decision's p against y over the valid zones (pooled and
mean per episode, as ``scripts/locate_auc.py``), and SR / SPL on all and on long trials.
Val split by default: analysis, not selection.

``--walk-to-target`` (privileged too) also changes where a walk to a zone ends: at the zone's
nearest pose that sees the target, where it has one, instead of its fixed anchor. It measures
how much of the distance to ``oracle_zone`` lies in the zone-level action space (one anchor per
zone, whatever the target) rather than in the choice of zone.

    .venv/bin/python scripts/belief_ceiling.py --suite small --split val \\
        --weights 0 0.1 0.2 0.3 0.5 1 --json docs/belief_ceiling.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from hydra.utils import instantiate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.baselines.potential import PotentialAgent, rank_auc  # noqa: E402
from loat_graph.conf.schema import compose  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import summarize  # noqa: E402
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneObs, ZoneRules  # noqa: E402
from loat_graph.sim.paths import distance_to_goals  # noqa: E402


class BlendedBelief(PotentialAgent):
    """``agent=potential`` with its probabilities blended with the truth (privileged: analysis
    only). Records the first decision's (p, y) over the valid zones of every episode."""

    def __init__(self, base: PotentialAgent, weight: float, walk_to_target: bool = False) -> None:
        if not 0.0 <= weight <= 1.0:
            raise ValueError(f"BlendedBelief: weight={weight} must lie in [0, 1]")
        self.__dict__.update(base.__dict__)
        self.weight, self.walk_to_target = weight, walk_to_target
        self.first: list[tuple[np.ndarray, np.ndarray]] = []

    def begin(self, env: ZoneNavEnv, seed: int) -> None:
        super().begin(env, seed)
        self._graph = env.graph
        self._recorded = False
        if self.walk_to_target:
            env.rules = target_walk_rules(env)

    def probabilities(self, obs: ZoneObs) -> np.ndarray:
        truth = (self._graph.full_features[:, obs.target] > 0).astype(np.float64)
        p = (1.0 - self.weight) * super().probabilities(obs) + self.weight * truth
        if not self._recorded:
            self.first.append((p[obs.valid], truth[obs.valid]))
            self._recorded = True
        return p


def target_walk_rules(env: ZoneNavEnv) -> ZoneRules:
    """The episode's rules with each zone's walk ending at its nearest pose that sees the target
    (where the zone has one; else at its anchor). The observations keep the anchor distances."""
    rules, world, goal = env.rules, env.env.world, env.env.goal
    dist = rules.anchor_dist.copy()  # (K, P)
    for z in range(rules.graph.n_zones):
        sees = goal & (rules.graph.pose_zone == z)
        if sees.any():
            dist[z] = distance_to_goals(
                world.graph.next_pose, sees, count_done=False, reverse=world.reverse
            )
    return ZoneRules(rules.graph, dist, rules.zone_cells)


def aucs(first: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    p = np.concatenate([a for a, _ in first])
    y = np.concatenate([b for _, b in first])
    per = [rank_auc(a, b) for a, b in first if 0 < b.sum() < len(b)]
    return {
        "auc": rank_auc(p, y),
        "mean_episode_auc": float(np.mean(per)),
        "zones_labelled": len(y),
        "positive_share": float(y.mean()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="val", choices=["val", "test"])
    ap.add_argument("--weights", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.5, 1.0])
    ap.add_argument("--limit", type=int, default=None, help="first N episodes")
    ap.add_argument(
        "--set",
        nargs="*",
        default=[],
        help="overrides of agent=potential, e.g. agent.search_cost=10 (default: its settings)",
    )
    ap.add_argument(
        "--walk-to-target",
        action="store_true",
        help="walks end at the zone's nearest pose that sees the target (privileged)",
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    episodes = load_episodes(suite_episode_file(args.suite, args.split))[: args.limit]
    base = instantiate(compose("eval", ["agent=potential", *args.set]).agent)
    rows = []
    print("| w | AUC | per-episode AUC | SR | SPL | SR (L>=5) | SPL (L>=5) |")
    print("|---|---|---|---|---|---|---|")
    for w in args.weights:
        agent = BlendedBelief(base, w, args.walk_to_target)
        s = summarize(run_episodes(agent, episodes, progress=False), n_boot=0)
        row = {"weight": w, **aucs(agent.first)}
        row.update({k: s[k] for k in ("n", "n_long", "sr", "spl", "sr_long", "spl_long")})
        rows.append(row)
        print(
            f"| {w:g} | {row['auc']:.3f} | {row['mean_episode_auc']:.3f} | {row['sr']:.3f} | "
            f"{row['spl']:.3f} | {row['sr_long']:.3f} | {row['spl_long']:.3f} |",
            flush=True,
        )
    if args.json:
        atomic_write_json(
            args.json,
            {
                "suite": args.suite,
                "split": args.split,
                "agent": "potential",
                "overrides": args.set,
                "walk_to_target": args.walk_to_target,
                "rows": rows,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
