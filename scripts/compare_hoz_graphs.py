#!/usr/bin/env python
"""Compare the project's room-type prior graphs with HOZ's own (docs/graphs.md, "Comparison").

Our graphs are built from the training scenes with map_prior=full restricted to HOZ's 22 classes
(what HOZ's detector reported), merged per room type with matching on those classes, and compared
after matching zones. With method=hoz a scene with fewer distinct views over the 22 classes than
zones cannot be clustered (bathrooms see at most three of the classes) and is left out of its
prior; the table's "scenes" column says how many entered. Skips cleanly when the shared reference data is absent.

    python scripts/compare_hoz_graphs.py --json docs/hoz_comparison.json
"""

from __future__ import annotations

import argparse
import sys

from loat_graph.graph import ZoneSettings, build_room_priors, build_zone_graph
from loat_graph.graph.compare import compare_prior, load_hoz_graphs
from loat_graph.io import atomic_write_json
from loat_graph.paths import shared_dir
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import load_world

FIELDS = (
    "node_corr",
    "node_corr_random",
    "class_corr",
    "edge_corr",
    "mean_edge_ours",
    "mean_edge_hoz",
    "edge_std_ours",
    "edge_std_hoz",
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--json", help="write the figures to this JSON file")
    ap.add_argument(
        "--methods", nargs="+", default=["hoz", "position"], choices=["hoz", "position"]
    )
    ap.add_argument("--zones", type=int, default=8)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args()
    shared = shared_dir()
    folder = shared / "data" / "hoz-reference" / "zone_graphs" if shared else None
    if folder is None or not folder.is_dir():
        print("HOZ reference graphs not found (shared/data/hoz-reference/zone_graphs); skipping")
        return 0
    hoz = load_hoz_graphs(folder)
    classes = next(iter(hoz.values())).classes
    worlds = [load_world(s.name) for s in load_scenes(split="train")]
    results = []
    print(
        "| method | seed | room type | scenes | node corr | random-match node corr | class-mean corr "
        "| edge corr | mean edge ours / HOZ | edge std ours / HOZ |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for method in args.methods:
        for seed in args.seeds:
            graphs, skipped = [], []
            for w in worlds:
                try:
                    settings = ZoneSettings(args.zones, "full", method, seed, categories=classes)
                    graphs.append(build_zone_graph(w.scene, w, settings))
                except ValueError as exc:  # fewer distinct views over 22 classes than zones
                    skipped.append(
                        {"scene": w.scene.name, "room_type": w.scene.room_type, "reason": str(exc)}
                    )
            priors = build_room_priors(graphs, match_on="recorded")
            for room, prior in priors.items():
                r = {
                    "method": method,
                    "seed": seed,
                    **compare_prior(prior, hoz[room]),
                    "skipped": [s["scene"] for s in skipped if s["room_type"] == room],
                }
                results.append(r)
                print(
                    f"| {method} | {seed} | {room} | {r['scenes']} | {r['node_corr']:.2f} | "
                    f"{r['node_corr_random']:.2f} | {r['class_corr']:.2f} | {r['edge_corr']:.2f} "
                    f"| {r['mean_edge_ours']:.3f} / {r['mean_edge_hoz']:.3f} "
                    f"| {r['edge_std_ours']:.3f} / {r['edge_std_hoz']:.3f} |"
                )
    if args.json:
        atomic_write_json(
            args.json,
            {
                "classes": list(classes),
                "zones": args.zones,
                "map_prior": "full",
                "results": results,
            },
        )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
