#!/usr/bin/env python
"""Can a walk to a zone end where the target is likely to be seen, without privileged input?
An analysis of the zone-level action space, not an agent to compare.

``scripts/belief_ceiling.py --walk-to-target`` showed that walks ending at the zone's nearest
pose that sees the target (privileged) lift the potential agent from 57.6 to 71.1 SPL on `small`
test long trials: most of the distance to ``oracle_zone`` lies in where a walk ends (one fixed
anchor per zone, whatever the target). This script asks how much of that a non-privileged walk
goal recovers.

A *pose model* predicts, for every pose and target, the probability that the pose sees the
target, from what the mapping run recorded there (the landmarks the pose sees under the map
prior, ``ZoneGraph.recorded``) and the room-type prior of the pose's zone. It is the potential
agent's network (:class:`~loat_graph.baselines.potential.PotentialModel`) applied to poses
instead of zones, trained on the **train** scenes' seen targets (labels: true visibility, a
training label only); its val AUC ranks the poses of each (scene, target).

Each zone's walk then ends at the zone's pose of highest predicted probability (``predicted``)
instead of its anchor (``anchor``); agents choose zones as before and observe the anchor
distances. For each mode the script prints, on the val split's (scene, target, zone) triples
whose zone sees the target, how often the walk's end pose sees it (``hit``), and SR / SPL of the
agents asked for. Val by default: analysis, not selection.

    .venv/bin/python scripts/walk_goals.py --json docs/walk_goals.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.affinity import CachedEncoder  # noqa: E402
from loat_graph.baselines.potential import PotentialModel, _auc  # noqa: E402
from loat_graph.baselines.zone_agents import llm_relevance  # noqa: E402
from loat_graph.conf.schema import compose  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.graph import ZoneGraph, ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import summarize  # noqa: E402
from loat_graph.policy.agent import ZoneAgent  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneRules  # noqa: E402
from loat_graph.scenes import load_scenes, vocabulary  # noqa: E402
from loat_graph.sim.paths import distance_to_goals  # noqa: E402
from loat_graph.sim.world import World, load_world  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402


def pose_inputs(g: ZoneGraph, prior: np.ndarray, world: World, target: int):
    """The pose model's inputs for every pose of a scene: (recorded views (P, V), present (V,),
    prior of the pose's zone for the target (P,)), all from the map (no ground truth)."""
    obs = (world.visibility.categories & g.recorded).astype(np.float32)
    present = (g.features > 0).any(0)
    return obs, present, prior[g.pose_zone, target].astype(np.float32)


def pose_training_set(
    graphs: SceneGraphs, split: str, targets: tuple[str, ...], per_scene: int, seed: int
):
    """(views (M, n, V), present (M, V), target (M,), prior (M, n), label (M, n)) over every
    (scene, eligible target) pair of ``split``, n = ``per_scene`` poses drawn per scene; labels
    are the poses' true visibility of the target (train scenes: a training label)."""
    rng = np.random.default_rng(seed)
    vocab = vocabulary()
    cols: list[list] = [[], [], [], [], []]
    for scene in load_scenes(split=split):
        g, prior = graphs.get(scene.name)
        world = load_world(scene.name)
        idx = rng.choice(g.n_poses, min(per_scene, g.n_poses), replace=False)
        for t in world.eligible_categories():
            if t not in targets:
                continue
            ti = vocab.index(t)
            obs, present, pt = pose_inputs(g, prior, world, ti)
            row = (obs[idx], present, ti, pt[idx], world.visibility.categories[idx, ti])
            for c, v in zip(cols, row, strict=True):
                c.append(v)
    dtypes = (torch.float32, torch.bool, torch.long, torch.float32, torch.float32)
    return tuple(
        torch.tensor(np.stack(c) if i != 2 else np.array(c), dtype=d)
        for i, (c, d) in enumerate(zip(cols, dtypes, strict=True))
    )


def train_pose_model(
    epochs: int = 200, per_scene: int = 120, seed: int = 0, suite: str = "study"
) -> tuple[PotentialModel, dict]:
    """Fit the pose model on the train scenes' seen targets (full-batch Adam, BCE, as the
    potential model); report the mean per-(scene, target) pose AUC on the val scenes."""
    torch.manual_seed(seed)
    graphs = SceneGraphs(ZoneSettings(), use_prior=True)
    vocab = vocabulary()
    emb = torch.from_numpy(CachedEncoder("all-MiniLM-L6-v2").embed(list(vocab)))
    model = PotentialModel(emb, torch.from_numpy(llm_relevance(vocab)))
    seen = load_suite(suite).seen
    tr = pose_training_set(graphs, "train", seen, per_scene, seed)
    va = pose_training_set(graphs, "val", seen, per_scene, seed)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3, weight_decay=1e-5)
    loss_fn = nn.BCEWithLogitsLoss()
    for _ in range(epochs):
        opt.zero_grad()
        loss = loss_fn(model(*tr[:4]), tr[4])
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        logits = model(*va[:4]).numpy()
    labels = va[4].numpy()
    per = [_auc(a, b) for a, b in zip(logits, labels, strict=True) if 0 < b.sum() < len(b)]
    meta = {
        "epochs": epochs,
        "per_scene": per_scene,
        "seed": seed,
        "train_loss": loss.item(),
        "pairs_train": len(tr[2]),
        "pairs_val": len(va[2]),
        "val_pose_auc": float(np.mean(per)),
    }
    return model, meta


@torch.no_grad()
def pose_probabilities(
    model: PotentialModel, g: ZoneGraph, prior: np.ndarray, world: World, target: int
) -> np.ndarray:
    """(P,) the pose model's probability that each pose sees ``target``."""
    obs, present, pt = pose_inputs(g, prior, world, target)
    logits = model(
        torch.from_numpy(obs)[None],
        torch.from_numpy(present)[None],
        torch.tensor([target]),
        torch.from_numpy(pt)[None],
    )
    return torch.sigmoid(logits[0]).numpy()


def walk_goal_poses(g: ZoneGraph, p: np.ndarray) -> np.ndarray:
    """(K,) each zone's member pose of highest ``p`` (ties: the anchor, then the lowest id)."""
    goals = np.empty(g.n_zones, np.int64)
    for z in range(g.n_zones):
        members = np.flatnonzero(g.pose_zone == z)
        best = members[p[members] == p[members].max()]
        goals[z] = g.anchor_pose[z] if g.anchor_pose[z] in best else best[0]
    return goals


def predicted_walk_rules(env: ZoneNavEnv, model: PotentialModel) -> ZoneRules:
    """The episode's rules with each zone's walk ending at :func:`walk_goal_poses` of the pose
    model's probabilities for the episode's target (non-privileged: map and prior only)."""
    rules, world, g = env.rules, env.env.world, env.graph
    goals = walk_goal_poses(g, pose_probabilities(model, g, env.prior, world, env.env.target_idx))
    dist = rules.anchor_dist.copy()  # (K, P)
    for z in np.flatnonzero(goals != g.anchor_pose):
        goal = np.zeros(g.n_poses, bool)
        goal[goals[z]] = True
        dist[z] = distance_to_goals(
            world.graph.next_pose, goal, count_done=False, reverse=world.reverse
        )
    return ZoneRules(g, dist, rules.zone_cells)


def with_predicted_walks(agent: ZoneAgent, model: PotentialModel) -> ZoneAgent:
    """``agent`` (same settings and state) whose episodes use :func:`predicted_walk_rules`."""

    class Walks(type(agent)):
        def begin(self, env: ZoneNavEnv, seed: int) -> None:
            super().begin(env, seed)
            env.rules = predicted_walk_rules(env, model)

    out = Walks.__new__(Walks)
    out.__dict__.update(agent.__dict__)
    return out


def hit_rates(model: PotentialModel, split: str, targets: tuple[str, ...]) -> dict:
    """Over the (scene, target, zone) triples of ``split`` whose zone sees the target: the share
    whose anchor sees it and the share whose predicted walk goal sees it."""
    graphs = SceneGraphs(ZoneSettings(), use_prior=True)
    vocab = vocabulary()
    anchor, predicted = [], []
    for scene in load_scenes(split=split):
        g, prior = graphs.get(scene.name)
        world = load_world(scene.name)
        for t in world.eligible_categories():
            if t not in targets:
                continue
            ti = vocab.index(t)
            sees = world.visibility.categories[:, ti]
            goals = walk_goal_poses(g, pose_probabilities(model, g, prior, world, ti))
            for z in np.flatnonzero(g.full_features[:, ti] > 0):
                anchor.append(sees[g.anchor_pose[z]])
                predicted.append(sees[goals[z]])
    return {
        "triples": len(anchor),
        "anchor": float(np.mean(anchor)),
        "predicted": float(np.mean(predicted)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="val", choices=["val", "test"])
    ap.add_argument("--agents", nargs="+", default=["potential", "llm_greedy_weighted"])
    ap.add_argument("--limit", type=int, default=None, help="first N episodes")
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--per-scene", type=int, default=120, help="poses drawn per training scene")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    t0 = time.time()
    model, meta = train_pose_model(args.epochs, args.per_scene, args.seed)
    meta["seconds"] = round(time.time() - t0, 1)
    print(f"pose model: val per-(scene, target) pose AUC {meta['val_pose_auc']:.3f}", flush=True)
    hits = hit_rates(model, args.split, load_suite(args.suite).targets_for(args.split))
    print(
        f"walk end sees the target ({hits['triples']} zones that see it): "
        f"anchor {hits['anchor']:.3f}, predicted {hits['predicted']:.3f}",
        flush=True,
    )
    episodes = load_episodes(suite_episode_file(args.suite, args.split))[: args.limit]
    rows = []
    print("| agent | walks | SR | SPL | SR (L>=5) | SPL (L>=5) |")
    print("|---|---|---|---|---|---|")
    for name in args.agents:
        base = instantiate(compose("eval", [f"agent={name}"]).agent)
        for mode, agent in (("anchor", base), ("predicted", with_predicted_walks(base, model))):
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
        doc = {"suite": args.suite, "split": args.split, "pose_model": meta, "hits": hits}
        atomic_write_json(args.json, {**doc, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
