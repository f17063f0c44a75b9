"""The share of episodes the zone-level environment cannot solve (docs/PROTOCOL.md, "Zone-level
agents"), measured three ways:

- ``anchor_walks_miss``: no walk between anchors (from the start to any anchor, or from any anchor
  to any other, with a look-around at each) ever sees the target, the protocol's ~3% figure;
  local searches are what reach these.
- ``oracle_fails``: :class:`~loat_graph.baselines.zone_agents.OracleZoneAgent` fails within the
  step limit (the headline: what no zone-choice strategy here is known to solve).
- ``explorer_never_sees``: among the oracle's failures, those where exhaustive exploration
  (nearest unvisited zone, then local searches of every zone) does not see the target even
  without a step limit (``explore_steps``): what the zone-level actions cannot reach at all.

    python -m loat_graph.baselines.solvability --suite small --split test --json out.json
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from loat_graph.baselines.zone_agents import NearestUnvisitedAgent, OracleZoneAgent
from loat_graph.episodes import EpisodeSpec, load_episodes, suite_episode_file
from loat_graph.eval.evaluate import episode_seed
from loat_graph.graph import ZoneGraph, ZoneSettings
from loat_graph.io import atomic_write_json
from loat_graph.policy.zone_env import anchor_distances
from loat_graph.sim.controller import GridController, Rehearsal
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.world import World, load_world


def anchor_walks_see(graph: ZoneGraph, world: World, start: int, goal: np.ndarray) -> bool:
    """True when some walk start -> anchor or anchor -> anchor (each ending in a full turn)
    passes a pose of ``goal`` (P,) bool: the grid controller's walks
    (``GridController(look_around=True).go_to``), rehearsed with no step limit."""
    dist = anchor_distances(graph, world)  # (K, P)
    walker = GridController(look_around=True)
    for p in (start, *graph.anchor_pose):
        for k in range(graph.n_zones):
            sim = Rehearsal(world, goal, int(p))
            walker.go_to(sim, None, dist=dist[k])
            if sim.success:
                return True
    return False


def solvability(
    episodes: Sequence[EpisodeSpec],
    settings: ZoneSettings | None = None,
    explore_steps: int = 5000,
    seed: int = 0,
    progress: bool = False,
) -> dict:
    """Counts and shares of the three measures (module docstring), overall and per room type."""
    oracle = OracleZoneAgent(settings)
    explorer = NearestUnvisitedAgent(settings)
    flags: dict[str, list[tuple[str, bool, bool, bool]]] = defaultdict(list)
    for ep in tqdm(episodes, disable=not progress, unit="ep", desc="solvability"):
        world = load_world(ep.scene)
        s = episode_seed(seed, ep.id)
        env = GridNavEnv(world, ep.target, ep.start, seed=s)
        env.reset()
        graph, _ = oracle.graphs.get(ep.scene)
        missed = not anchor_walks_see(graph, world, env.pose_id, env.goal)
        oracle.run_episode(env, s)
        failed = not env.success
        never = False
        if failed:
            long_env = GridNavEnv(world, ep.target, ep.start, max_steps=explore_steps, seed=s)
            long_env.reset()
            explorer.run_episode(long_env, s)
            never = not long_env.success
        flags[ep.room_type].append((ep.id, missed, failed, never))

    def block(rows: list[tuple[str, bool, bool, bool]]) -> dict:
        n = len(rows)
        out: dict = {"n": n}
        for j, key in enumerate(("anchor_walks_miss", "oracle_fails", "explorer_never_sees"), 1):
            c = sum(r[j] for r in rows)
            out[key] = c
            out[f"{key}_share"] = c / n if n else None
        return out

    everything = [r for rows in flags.values() for r in rows]
    return {
        **block(everything),
        "per_room": {k: block(v) for k, v in flags.items()},
        "oracle_failed_ids": [r[0] for r in everything if r[2]],
    }


def main(argv: Sequence[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="test")
    ap.add_argument("--limit", type=int, default=None, help="first N episodes")
    ap.add_argument("--json", default=None, help="write the report here")
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args(argv)
    episodes = load_episodes(suite_episode_file(args.suite, args.split))[: args.limit]
    report = {
        "suite": args.suite,
        "split": args.split,
        **solvability(episodes, progress=args.progress),
    }
    text = json.dumps({k: v for k, v in report.items() if k != "oracle_failed_ids"}, indent=1)
    print(text)
    if args.json:
        atomic_write_json(args.json, report)
    return report


if __name__ == "__main__":
    main()
