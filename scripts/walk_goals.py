#!/usr/bin/env python
"""Can a walk to a zone end where the target is likely to be seen, without privileged input?
And how good a zone belief do the map's per-pose views give? An analysis of the zone-level task,
not an agent to compare.

``scripts/belief_ceiling.py --walk-to-target`` showed that walks ending at the zone's nearest
pose that sees the target (privileged) lift the potential agent from 57.6 to 71.1 SPL on `small`
test long trials: most of the distance to ``oracle_zone`` lies in where a walk ends (one fixed
anchor per zone, whatever the target). This script asks how much of that a non-privileged walk
goal recovers.

It uses the shipped pose model (:mod:`loat_graph.baselines.pose_belief`: the probability that a
pose sees the target, from the landmarks the map records at the pose and the room-type prior;
trained on the train scenes). Each zone's walk ends at the zone's pose of highest predicted
probability (``predicted``: the benchmark setting ``walk_goal=pose_model``, ``loat-eval
walk_goal=pose_model``) instead of its anchor (``anchor``); the agents choose zones by their own
rules, reading the distances to the walk goals. For each mode the script prints, on the split's
(scene, target, zone) triples whose zone sees the target, how often the walk's end pose sees it
(``hit``), the mean per-(scene, target) AUC of two zone beliefs against the zones that see the
target (the potential model's, and the pose model's zone means, ``target_prior=pose_model``),
and SR / SPL of the agents asked for. Val by default: analysis, not selection.

    .venv/bin/python scripts/walk_goals.py --json docs/walk_goals.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.baselines.pose_belief import (  # noqa: E402
    load_pose_models,
    pose_probabilities,
    pose_views,
    zone_means,
)
from loat_graph.baselines.potential import load_potential, rank_auc  # noqa: E402
from loat_graph.conf.schema import compose  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.graph import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import summarize  # noqa: E402
from loat_graph.policy.agent import ZoneAgent  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.scenes import load_scenes, vocabulary  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402

#: the agents the script compares, by their loat-eval overrides.
AGENTS = {
    "potential": ["agent=potential"],
    "llm_greedy_weighted": ["agent=llm_greedy_weighted"],
    "potential_pose": ["agent=potential_pose"],
}


def predicted(agent: ZoneAgent) -> ZoneAgent:
    """``agent`` with ``walk_goal=pose_model`` (as ``loat-eval walk_goal=pose_model``)."""
    agent.walk_goal = "pose_model"
    return agent


def beliefs(split: str, targets: tuple[str, ...]) -> dict:
    """Over the (scene, target) pairs of ``split``: the share of the zones that see the target
    whose anchor, and whose predicted walk goal, sees it; and the mean per-pair AUC of the
    potential model's and the pose model's zone beliefs (from the map at an episode's start)."""
    graphs = SceneGraphs(ZoneSettings(), use_prior=True)
    vocab, zone_model = vocabulary(), load_potential()
    models = load_pose_models()
    anchor, predicted, auc_zone, auc_pose = [], [], [], []
    for scene in load_scenes(split=split):
        g, room = graphs.get(scene.name)
        world = load_world(scene.name)
        for t in world.eligible_categories():
            if t not in targets:
                continue
            ti = vocab.index(t)
            sees, y = world.goal_mask(t), g.full_features[:, ti] > 0
            model = models.for_scene(g.scene)[0]
            p = pose_probabilities(model, g, room, pose_views(g, world), np.array([ti]))[0]
            goals = graphs.walk_goals(scene.name, "pose_model")[:, ti]
            anchor += [sees[g.anchor_pose[z]] for z in np.flatnonzero(y)]
            predicted += [sees[goals[z]] for z in np.flatnonzero(y)]
            if not 0 < y.sum() < len(y):
                continue
            with torch.no_grad():
                zp = zone_model(
                    torch.from_numpy(np.array(g.features, np.float32))[None],
                    torch.from_numpy((g.features > 0).any(0))[None],
                    torch.tensor([ti]),
                    torch.from_numpy(room[:, ti].astype(np.float32))[None],
                )[0].numpy()
            auc_zone.append(rank_auc(zp, y))
            auc_pose.append(rank_auc(zone_means(g, p), y))
    return {
        "zones_seeing": len(anchor),
        "hit_anchor": float(np.mean(anchor)),
        "hit_predicted": float(np.mean(predicted)),
        "pairs": len(auc_zone),
        "auc_zone_model": float(np.mean(auc_zone)),
        "auc_pose_model": float(np.mean(auc_pose)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="val", choices=["val", "test"])
    ap.add_argument("--agents", nargs="+", default=list(AGENTS), choices=list(AGENTS))
    ap.add_argument("--limit", type=int, default=None, help="first N episodes")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    b = beliefs(args.split, load_suite(args.suite).targets_for(args.split))
    print(
        f"walk end sees the target ({b['zones_seeing']} zones that see it): "
        f"anchor {b['hit_anchor']:.3f}, predicted {b['hit_predicted']:.3f}\n"
        f"zone belief AUC ({b['pairs']} (scene, target) pairs): potential model "
        f"{b['auc_zone_model']:.3f}, pose model's zone means {b['auc_pose_model']:.3f}",
        flush=True,
    )
    episodes = load_episodes(suite_episode_file(args.suite, args.split))[: args.limit]
    rows = []
    print("| agent | walks | SR | SPL | SR (L>=5) | SPL (L>=5) |")
    print("|---|---|---|---|---|---|")
    for name in args.agents:
        base = instantiate(compose("eval", AGENTS[name]).agent)
        other = predicted(instantiate(compose("eval", AGENTS[name]).agent))
        for mode, agent in (("anchor", base), ("predicted", other)):
            s = summarize(run_episodes(agent, episodes, progress=False), n_boot=0)
            row = {"agent": name, "walks": mode}
            row.update({k: s[k] for k in ("n", "n_long", "sr", "spl", "sr_long", "spl_long")})
            rows.append(row)
            print(
                f"| {name} | {mode} | {row['sr']:.3f} | {row['spl']:.3f} | "
                f"{row['sr_long']:.3f} | {row['spl_long']:.3f} |",
                flush=True,
            )
    if args.json:
        meta = {"suite": args.suite, "split": args.split, "pose_model": load_pose_models().digest}
        atomic_write_json(args.json, {**meta, "beliefs": b, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
