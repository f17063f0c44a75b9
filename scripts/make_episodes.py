#!/usr/bin/env python
"""Generate evaluation episodes deterministically (protocol: Episodes); see docs/episodes.md.

    python scripts/make_episodes.py --all                       # the committed suites
    python scripts/make_episodes.py --targets Mug Apple --names FloorPlan22 FloorPlan24 \\
        --per-room-type 50 --out my_episodes.json.gz            # a user's own suite
    python scripts/make_episodes.py --suite my_suite.yaml --split test \\
        --scenes my_scenes.json.gz --id-prefix mine- --out mine_test.json.gz

--scenes FILE is the scene file (default: the data folder's, $LOAT_GRAPH_DATA/scenes/ithor.json.gz
or the package's); --names picks scenes of it by name (default: the --split's scenes).
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

from loat_graph.episodes import committed_episode_file, generate_episodes, save_episodes
from loat_graph.scenes import (
    default_scene_file,
    is_data_scene_file,
    load_scenes,
    scene_file_digest,
    use_scene_file,
)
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
    prefix: str = "",
    **meta: object,
) -> None:
    worlds = [make_world(s) for s in scenes]
    eps = generate_episodes(
        worlds, targets, unseen, per_room_type=per_room, seed=seed, prefix=prefix
    )
    if prefix:
        meta["id_prefix"] = prefix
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
    ap.add_argument(
        "--scenes",
        nargs="+",
        metavar="FILE",
        help="the scene file (default: the data folder's, i.e. the iTHOR file)",
    )
    ap.add_argument("--scene-file", help="the same as --scenes FILE (the older name)")
    ap.add_argument("--names", nargs="+", help="scene names of the file (instead of a split)")
    ap.add_argument(
        "--id-prefix",
        default="",
        help="prefix of every episode id (e.g. 'mine-'), so files for two scene sets never clash",
    )
    ap.add_argument("--per-room-type", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    scene_file = args.scene_file
    if args.scenes:
        if len(args.scenes) != 1 or not Path(args.scenes[0]).is_file():
            ap.error(
                f"--scenes takes one scene file now (got {' '.join(args.scenes)}, not a file); "
                "scene names go to --names"
            )
        if scene_file and Path(scene_file) != Path(args.scenes[0]):
            ap.error("give the scene file once: --scenes FILE or --scene-file FILE")
        scene_file = args.scenes[0]
    try:
        load_scenes(scene_file)  # validated here: a bad file is one line naming it
    except (FileNotFoundError, ValueError) as exc:
        ap.exit(2, f"make_episodes.py: {exc}\n")
    with use_scene_file(scene_file):  # every world is read from it
        run(ap, args)


def run(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if args.all:
        if not is_data_scene_file() or args.id_prefix:
            ap.error("--all rewrites the committed files: no --scenes or --id-prefix with it")
        for (suite_name, split), seed in SEEDS.items():
            suite = load_suite(suite_name)
            build(
                load_scenes(split=split),
                list(suite.targets_for(split)),
                list(suite.unseen),
                args.per_room_type,
                seed,
                committed_episode_file(suite_name, split),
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
    scenes = load_scenes(split=None if args.names else args.split, names=args.names)
    if args.out is None:
        ap.error("--out is required for a custom suite")
    build(
        scenes,
        targets,
        unseen,
        args.per_room_type,
        args.seed,
        args.out,
        prefix=args.id_prefix,
        scene_file=str(default_scene_file()),
        scene_file_digest=scene_file_digest(),
        suite=name,
        split=args.split or "custom",
    )


if __name__ == "__main__":
    main()
