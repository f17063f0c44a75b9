#!/usr/bin/env python
"""Which poses should a walk to a zone pass, and where should it end? An analysis of the
controller's walks (``walk_goal=pose_model``), not an agent to compare. Its ``ties`` and
``near_ties`` modes (with ``--candidates 16``) were then built into the package as the settings
``walk_goal=pose_model_ties`` and ``walk_goal=near`` (:mod:`loat_graph.policy.walks`; there a
local search keeps its greedy walk); this script still patches ``walk_goal=pose_model``'s walks.

With ``walk_goal=pose_model`` a walk to a zone ends at the zone's pose that the shipped pose
model rates most likely to see the target, whatever the pose the agent starts from. It follows
the first shortest path in SAVN's action order (MoveAhead first, LookUp and LookDown last). This
script changes only the controller's walks to zones, on the trainer's validation episodes, and
leaves everything the agents read as it is. Their distance inputs still read the walk goals'
distances, so a trained policy meets walks it was not trained with, and its figures are
zero-shot. The walk modes:

- ``fixed``: the package's walks (the reference of every paired difference);
- ``ties``: the same goal and the same number of actions, the tie between shortest paths broken
  by the largest sum of the pose model's probabilities over the poses passed (dynamic
  programming over the goal's distance table; a local search's walk to its nearest unreached
  cell is tie-broken the same way);
- ``ties_truth``: the same with the poses that truly see the target (privileged: a ceiling of
  what tie-breaking can give);
- ``near`` with ``--lam L``: the end pose depends on where the agent stands: the zone's pose
  maximising p - L * d, where p is the pose model's probability and d is the actions from the
  agent's pose (``near`` + ``ties``: ``near_ties``); ``--candidates M`` restricts the choice to
  the zone's M poses of highest p (a table a batched environment could hold).

For every agent and mode it prints SR / SPL (all and long trials) and the paired difference from
``fixed`` (``loat_graph.metrics.paired_difference``: a bootstrap clustered by room type and scene).
Its runs patch ``ZoneRules.decide``, ``GridController.go_to`` and ``greedy_action`` in this process
only (the batched trainer's environment does not change). ``--suite S --split test`` runs a suite's
test episodes instead, once the modes and ``--lam`` are fixed: ``--lam``'s default (0.01) was
picked on the trainer's val episodes from 0.005, 0.01 and 0.02 (docs/training.md, "Where a walk
passes and where it ends").

    .venv/bin/python scripts/walk_paths.py --json docs/walk_paths/val.json \\
        --checkpoints RUN/seed0/hoz/best.pt ...
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from scipy.sparse.csgraph import dijkstra

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.a3c.config import RunConfig  # noqa: E402
from loat_graph.a3c.method import load_agent  # noqa: E402
from loat_graph.a3c.trainer import validation_episodes  # noqa: E402
from loat_graph.baselines.pose_belief import (  # noqa: E402
    load_pose_models,
    pose_probabilities,
    pose_views,
)
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.graph import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import paired_difference, summarize  # noqa: E402
from loat_graph.policy import zone_env  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.sim import controller as ctl  # noqa: E402
from loat_graph.sim.paths import reversed_graph  # noqa: E402
from loat_graph.study.methods import training_free_agent  # noqa: E402

MODES = ("fixed", "ties", "ties_truth", "near", "near_ties")


class Walks:
    """The controller's walks to zones under ``mode`` (module docstring). ``mode`` may change
    between runs: the scenes' graphs, beliefs and move tables are kept for every mode."""

    def __init__(self, mode: str, lam: float, zones: ZoneSettings, candidates: int = 0) -> None:
        if mode not in MODES:
            raise SystemExit(f"walk mode {mode!r}: expected one of {', '.join(MODES)}")
        if candidates < 0:
            raise SystemExit(f"--candidates {candidates}: expected 0 (every pose) or more")
        self.mode, self.lam, self.candidates = mode, lam, candidates
        self.graphs = SceneGraphs(zones)
        self._belief: dict = {}
        self._moves: dict = {}
        self._forward: dict = {}
        self._goal: np.ndarray | None = None  # the near walk's goal mask, for go_to

    def belief(self, env, truth: bool = False) -> np.ndarray:  # noqa: ANN001 - a GridNavEnv
        """(P,) the pose model's probability that each pose sees the target (``truth``: whether
        it does)."""
        key = (env.world.scene.name, env.target, truth)
        if key not in self._belief:
            w = env.world
            if truth:
                p = w.visibility.categories[:, env.target_idx]
            else:
                g = self.graphs.graph(w.scene.name)
                room = self.graphs.room_prior(w.scene.name)
                model = load_pose_models().for_scene(w.scene.name)[0]
                c = np.array([g.vocab.index(env.target)])
                p = pose_probabilities(model, g, room, pose_views(g, w), c)[0]
            self._belief[key] = np.asarray(p, np.float64)
        return self._belief[key]

    def moves(self, env, dist: np.ndarray) -> np.ndarray | None:  # noqa: ANN001
        """The walk's move table toward ``dist``'s goal, None for the greedy walk."""
        if self.mode not in ("ties", "ties_truth", "near_ties"):
            return None
        truth = self.mode == "ties_truth"
        key = (env.world.scene.name, env.target, truth, hash(dist.tobytes()))
        if key not in self._moves:
            value = self.belief(env, truth)
            self._moves[key] = ctl.tie_broken_moves(env.next_pose, dist[None], value)[0]
        return self._moves[key]

    def from_here(self, env) -> np.ndarray:  # noqa: ANN001
        """(P,) actions from the agent's pose to every pose (inf where unreachable)."""
        scene = env.world.scene.name
        if scene not in self._forward:
            self._forward[scene] = reversed_graph(env.world.graph.next_pose).T.tocsr()
        return dijkstra(
            self._forward[scene], directed=True, indices=[env.pose_id], unweighted=True
        )[0]

    def near_goal(self, rules: zone_env.ZoneRules, env, zone: int) -> np.ndarray:  # noqa: ANN001
        """(P,) bool the near walk's goal in ``zone``: the pose maximising p - lam * d over the
        zone's poses (its ``candidates`` best, with ``--candidates``)."""
        graph = rules.graph
        members = np.flatnonzero(graph.pose_zone == zone)
        b = self.belief(env)[members]
        if self.candidates:
            # The zone's M poses of highest belief, best first; ties as the package's walk
            # goals break them (the anchor, then the lowest pose id), so M = 1 is its goal
            # and the argmax below keeps that order.
            order = np.lexsort((members, members != graph.anchor_pose[zone], -b))
            keep = order[: self.candidates]
            members, b = members[keep], b[keep]
        d = self.from_here(env)[members]
        score = b - self.lam * np.where(np.isfinite(d), d, 1e9)
        goal = np.zeros(graph.n_poses, bool)
        goal[members[score.argmax()]] = True
        return goal

    @contextlib.contextmanager
    def patched(self) -> Iterator[None]:
        """``ZoneRules.decide``, ``GridController.go_to`` and the controller's
        ``greedy_action`` with this mode's walks."""
        walks = self
        decide, go_to, greedy = (
            zone_env.ZoneRules.decide,
            ctl.GridController.go_to,
            ctl.greedy_action,
        )
        current: list = [None]  # the move table of the walk under way (None: greedy)

        def go_to_(self, env, goal, on_pose=None, dist=None, moves=None, then=None):  # noqa: ANN001, ANN202
            if moves is not None or then is not None:
                raise SystemExit("walk_paths.py changes the walks of walk_goal=pose_model only")
            if walks._goal is not None:  # decide_'s near walk: to its goal, not the table's
                goal, dist, walks._goal = walks._goal, None, None
            if dist is None:
                dist = self.distances(env, goal)
            current[0] = walks.moves(env, dist)
            try:
                return go_to(self, env, goal, on_pose=on_pose, dist=dist)
            finally:
                current[0] = None

        def greedy_(next_pose: np.ndarray, dist: np.ndarray, pose_id: int) -> int:
            moves = current[0]
            return greedy(next_pose, dist, pose_id) if moves is None else int(moves[pose_id])

        def decide_(self, env, zone, visited, visited_cells, controller, search, on_pose=None):  # noqa: ANN001, ANN202
            kind, _ = self.plan(zone, env.pose_id, visited, visited_cells)
            if kind == "anchor" and walks.mode in ("near", "near_ties"):
                walks._goal = walks.near_goal(self, env, zone)  # ZoneRules.decide walks there
            try:
                return decide(self, env, zone, visited, visited_cells, controller, search, on_pose)
            finally:
                walks._goal = None

        zone_env.ZoneRules.decide, ctl.GridController.go_to = decide_, go_to_
        ctl.greedy_action = greedy_
        try:
            yield
        finally:
            zone_env.ZoneRules.decide, ctl.GridController.go_to = decide, go_to
            ctl.greedy_action = greedy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--lam", type=float, default=0.01, help="near: actions' weight against p")
    ap.add_argument("--rules", nargs="*", default=["potential_pose", "potential_searched"])
    ap.add_argument(
        "--candidates",
        type=int,
        default=0,
        help="near: choose among each zone's M poses of highest belief (0: all of them)",
    )
    ap.add_argument("--checkpoints", nargs="*", default=[], help="best.pt of zone policies")
    ap.add_argument("--n-zones", type=int, default=16, help="the rules' zones (the study's)")
    ap.add_argument("--val-episodes", type=int, default=1000)
    ap.add_argument(
        "--suite", default=None, help="a suite's own episodes instead of the trainer's val ones"
    )
    ap.add_argument("--split", default="val", choices=["val", "test"], help="with --suite")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    zones = ZoneSettings(n_zones=args.n_zones)
    run = RunConfig(
        suite="study",
        val_suites=("hoz22", "small"),
        val_episodes=args.val_episodes,
        graph=zones,
        target_prior="pose_model",
        walk_goal="pose_model",
    )
    if args.suite is None:
        if args.split != "val":
            raise SystemExit("--split test needs --suite: the trainer's episodes are val ones")
        episodes = validation_episodes(run)
    else:
        episodes = load_episodes(suite_episode_file(args.suite, args.split))
    makers = {
        name: (lambda n=name: training_free_agent(n, [f"n_zones={args.n_zones}"], "pose_model"))
        for name in args.rules
    }
    makers.update({str(ck): (lambda c=ck: load_agent(c)) for ck in args.checkpoints})
    modes = ["fixed", *(m for m in args.modes if m != "fixed")]
    rows, fixed = [], {}
    print("| agent | walks | SR | SPL | SR (L>=5) | SPL (L>=5) | SPL - fixed | L>=5 - fixed |")
    print("|---|---|---|---|---|---|---|---|")
    walks = Walks("fixed", args.lam, zones, args.candidates)
    for mode in modes:
        walks.mode = mode
        for name, make in makers.items():
            with walks.patched():
                results = run_episodes(make(), episodes, progress=False)
            # The two suites' episode ids overlap: pair by position in the one episode list.
            results = [dataclasses.replace(r, id=str(i)) for i, r in enumerate(results)]
            s = summarize(results, n_boot=0)
            row = {"agent": name, "walks": mode, "lam": args.lam if "near" in mode else None}
            row.update({k: s[k] for k in ("n", "n_long", "sr", "spl", "sr_long", "spl_long")})
            if mode == "fixed":
                fixed[name] = results
                diff = ""
            else:
                row["diff"] = paired_difference(results, fixed[name], "spl")
                row["diff_long"] = paired_difference(results, fixed[name], "spl", long_only=True)
                diff = " | ".join(
                    f"{d['mean']:+.3f} [{d['ci'][0]:+.3f}, {d['ci'][1]:+.3f}]"
                    for d in (row["diff"], row["diff_long"])
                )
            rows.append(row)
            print(
                f"| {name} | {mode} | {row['sr']:.3f} | {row['spl']:.3f} | {row['sr_long']:.3f} "
                f"| {row['spl_long']:.3f} | {diff or ' | '} |",
                flush=True,
            )
    if args.json:
        meta = {
            "episodes": len(episodes),
            "suite": args.suite or "the trainer's val episodes (hoz22, small)",
            "split": args.split,
            "n_zones": args.n_zones,
            "lam": args.lam,
            "candidates": args.candidates,
            "pose_model": load_pose_models().digest,
        }
        atomic_write_json(args.json, {**meta, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
