#!/usr/bin/env python
"""Generate evaluation episodes deterministically (protocol: Episodes); see docs/episodes.md.

    python scripts/make_episodes.py --all                       # the committed suites
    python scripts/make_episodes.py --targets Mug Apple --scenes FloorPlan22 FloorPlan24 \\
        --per-room-type 50 --out my_episodes.json.gz            # a user's own suite
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

from loat_graph.episodes import generate_episodes, save_episodes, suite_episode_file
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import make_world
from loat_graph.suites import load_suite

SEEDS = {
    ("hoz22", "val"): 1022,
    ("hoz22", "test"): 2022,
    ("small", "val"): 1062,
    ("small", "test"): 2062,
}


def build(
    scenes: list,
    targets: list[str],
    unseen: list[str],
    per_room: int,
    seed: int,
    out: Path,
    **meta: object,
) -> None:
    worlds = [make_world(s) for s in scenes]
    eps = generate_episodes(worlds, targets, unseen, per_room_type=per_room, seed=seed)
    save_episodes(out, eps, seed=seed, per_room_type=per_room, **meta)
    by_room = collections.Counter(e.room_type for e in eps)
    n_long = sum(e.shortest_path >= 5 for e in eps)
    print(f"{out}: {len(eps)} episodes {dict(by_room)}, {n_long} with L >= 5")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--all", action="store_true", help="regenerate every committed suite/split")
    ap.add_argument("--suite", help="hoz22, small, or a suite YAML file")
    ap.add_argument("--split", choices=["val", "test", "train"])
    ap.add_argument("--targets", nargs="*", help="categories (instead of a suite)")
    ap.add_argument("--unseen", nargs="*", default=[], help="categories to label unseen")
    ap.add_argument("--scenes", nargs="*", help="scene names (instead of a split)")
    ap.add_argument("--scene-file", help="a scene file of your own (default: the iTHOR file)")
    ap.add_argument("--per-room-type", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.all:
        for (suite_name, split), seed in SEEDS.items():
            suite = load_suite(suite_name)
            build(
                load_scenes(split=split),
                list(suite.targets_for(split)),
                list(suite.unseen),
                args.per_room_type,
                seed,
                suite_episode_file(suite_name, split),
                suite=suite_name,
                split=split,
            )
        return
    if args.targets:
        targets, unseen, name = args.targets, args.unseen, "custom"
    elif args.suite:
        suite = load_suite(args.suite)
        targets, unseen, name = (
            list(suite.targets_for(args.split or "test")),
            list(suite.unseen),
            suite.name,
        )
    else:
        ap.error("give --all, --suite or --targets")
    scenes = load_scenes(
        args.scene_file, split=None if args.scenes else args.split, names=args.scenes
    )
    if args.out is None:
        ap.error("--out is required for a custom suite")
    build(
        scenes,
        targets,
        unseen,
        args.per_room_type,
        args.seed,
        args.out,
        suite=name,
        split=args.split or "custom",
    )


if __name__ == "__main__":
    main()
