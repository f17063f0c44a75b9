"""Fidelity report: how faithful the grid benchmark is to AI2-THOR (docs/fidelity.md).

    .venv/bin/python scripts/fidelity.py --doc docs/fidelity.md        # rewrite the tracked report
    .venv/bin/python scripts/fidelity.py --json /tmp/fidelity.json    # figures only, docs untouched

Measures metadata/layout agreement, the detector's recall on ALFRED's openable poses, grid
shortest paths against AllenAct's NavMesh lengths (skipped when ../shared is absent), eligible
targets per scene and the distribution of L in the committed episode files.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.bench import fidelity as fid  # noqa: E402
from loat_graph.bench.navmesh import (  # noqa: E402
    ALLENACT_DIR,
    REACH,
    load_allenact_episodes,
    navmesh_comparison,
)
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.io import atomic_write_json, atomic_write_text  # noqa: E402
from loat_graph.paths import shared_dir  # noqa: E402
from loat_graph.scenes import load_scenes  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402

SUITES = ("hoz22", "small")
EPISODE_SPLITS = ("val", "test")


def compute(scene_names: list[str] | None = None) -> dict:
    """Every figure of the report (the JSON document)."""
    t0 = time.perf_counter()
    scenes = load_scenes(names=scene_names)
    out: dict = {"scenes": len(scenes)}

    checks = [c for s in scenes for c in fid.check_openable_poses(s)]
    openable = fid.openable_summary(checks)
    out["openable"] = openable
    out["visibility_recall_openable"] = openable["recall"]
    out["footprint"] = fid.footprint_summary(scenes)

    suites = {name: load_suite(name) for name in SUITES}
    per_scene = []
    for s in scenes:
        row = fid.scene_summary(load_world(s.name))
        for name, suite in suites.items():
            targets = suite.targets_for("test")
            row[f"eligible_{name}"] = sum(t in row["eligible"] for t in targets)
        per_scene.append(row)
    out["per_scene"] = per_scene
    out["never_eligible"] = fid.never_eligible_summary(per_scene)
    out["split_components"] = [
        r["scene"] for r in per_scene if r["cells_component"] < r["cells_total"]
    ]

    out["l_distribution"] = {}
    for suite in SUITES:
        for split in EPISODE_SPLITS:
            path = suite_episode_file(suite, split)
            if path.exists():
                out["l_distribution"][f"{suite}_{split}"] = fid.l_distribution(load_episodes(path))

    shared = shared_dir()
    root = None if shared is None else shared / ALLENACT_DIR
    if root is None or not root.is_dir():
        out["navmesh"] = None
        out["navmesh_skipped"] = (
            "the shared reference data (../shared) is absent"
            if shared is None
            else f"no {ALLENACT_DIR} under {shared}"
        )
        out["navmesh_path_corr"] = out["navmesh_median_ratio"] = None
    else:
        nav = navmesh_comparison(scenes, load_allenact_episodes(root))
        out["navmesh"] = nav
        out["navmesh_path_corr"] = nav["goal_rule"]["pearson"]
        out["navmesh_median_ratio"] = nav["goal_rule"]["median_ratio"]
        out["navmesh_episodes"] = nav["goal_rule"]["episodes"]
    out["seconds"] = time.perf_counter() - t0
    return out


# ---------------------------------------------------------------- markdown


def _f(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _table(header: list[str], rows: list[list[object]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines + [""]


def render(doc: dict, command: str) -> str:
    op, fp = doc["openable"], doc["footprint"]
    md = [
        "# Fidelity of the grid benchmark to AI2-THOR",
        "",
        f"Written by `{command}` (do not edit by hand; rerun it). {doc['scenes']} scenes, "
        f"{doc['seconds']:.1f} s.",
        "",
        "## Summary",
        "",
    ]
    summary = [
        [
            "Detector recall on ALFRED openable poses",
            f"{_f(op['recall'])} "
            f"({op['visible']}/{op['matched']} matched; {op['unmatched']} unmatched)",
        ],
        [
            "Openable poses on the reachable grid / in the largest component",
            f"{_f(op['share_on_grid'])} / {_f(op['share_in_component'])}",
        ],
        ["Openable receptacles moved > 0.1 m", f"{op['moved']} of {op['matched']}"],
        [
            "Floor-standing objects covering reachable cells",
            f"{fp['objects_covering']} of {fp['objects_checked']} ({fp['cells_covered']} cells)",
        ],
        ["Scenes whose grid is not one piece", ", ".join(doc["split_components"]) or "none"],
    ]
    if doc["navmesh"] is not None:
        g = doc["navmesh"]["goal_rule"]
        summary += [
            [
                "Grid vs NavMesh path length: Pearson / median ratio (episodes)",
                f"{_f(g['pearson'])} / {_f(g['median_ratio'])} ({g['episodes']})",
            ]
        ]
    else:
        summary += [["Grid vs NavMesh path length", f"skipped: {doc['navmesh_skipped']}"]]
    if doc["l_distribution"]:
        summary += [
            [
                "Share of episodes with L >= 5",
                ", ".join(f"{k} {_f(d['share_long'])}" for k, d in doc["l_distribution"].items()),
            ]
        ]
    md += _table(["Figure", "Value"], summary)

    md += [
        "## Metadata against layouts",
        "",
        "The object metadata (procthor's dump) and the layouts (alfworld's reachable grid and "
        "openable poses) come from different AI2-THOR versions. Non-pickupable objects whose "
        f"AABB bottom is below {fid.FLOOR_STANDING_BOTTOM} m stand on the floor; where their "
        "AABB footprint strictly contains reachable cell centres, the object may have moved "
        "between versions (or its AABB is larger than the object: rotated or L-shaped "
        "furniture, a counter's overhang).",
        "",
    ]
    md += _table(
        ["Type", "Checked", "Covering", "Cells covered"],
        [[t, v["checked"], v["covering"], v["cells"]] for t, v in fp["per_type"].items()],
    )
    md += ["Largest conflicts:", ""]
    md += _table(
        ["Scene", "Type", "Cells"],
        [[w["scene"], w["object_type"], w["cells"]] for w in fp["worst"]],
    )
    md += [
        f"Openable receptacles whose matched metadata object lies more than "
        f"{fid.MOVED_DISTANCE} m (horizontally) from the position in ALFRED's objectId: "
        f"{op['moved']} of {op['matched']} ({op['moved_3d']} in 3D: the y of some objects' "
        "pivot differs between versions).",
        "",
    ]
    if op["moved_per_type"]:
        md += _table(["Type", "Moved"], [[t, n] for t, n in op["moved_per_type"].items()])

    md += [
        "## Detector recall on openable poses",
        "",
        "Each ALFRED openable pose (position, rotation, horizon, which may be -30: looking up) "
        "should see its receptacle. The receptacle is matched to the metadata object of the "
        "same type nearest (3D) to the position in its objectId among those within "
        f"{fid.MATCH_DISTANCE} m horizontally (never by id string; stacked drawers share x "
        "and z, and the y of some pivots differs between versions), "
        "and is visible when `visibility_at(scene, [[x, z]], DetectorConfig(), "
        "rotations=[rotation], horizons=(horizon,))` says so.",
        "",
        f"Recall {_f(op['recall'], 4)}: {op['visible']} of {op['matched']} matched poses "
        f"({op['poses']} poses, {op['unmatched']} unmatched). Goal: at least 0.95.",
        "",
        "Unmatched (no metadata object of the type within the distance: the receptacle moved "
        "far or is absent in the metadata's version): "
        + (", ".join(f"{t} {n}" for t, n in op["unmatched_per_type"].items()) or "none")
        + ".",
        "",
    ]
    if op["recall_per_failing_type"]:
        md += ["Types where it fails:", ""]
        md += _table(
            ["Type", "Poses", "Visible", "Recall"],
            [
                [t, v["poses"], v["visible"], _f(v["recall"])]
                for t, v in op["recall_per_failing_type"].items()
            ],
        )
        md += [
            "Failures: "
            + ", ".join(f"{f['scene']} {f['object_type']}" for f in op["failures"])
            + ".",
            "",
        ]

    md += [
        "## Grids and eligible targets per scene",
        "",
        "Cells of the largest connected component against all reachable cells; eligible "
        "categories (some instance visible from a pose of the component), and how many of "
        "each suite's targets (test list) are eligible.",
        "",
    ]
    md += _table(
        [
            "Scene",
            "Room",
            "Split",
            "Cells (component/all)",
            "Eligible",
            "hoz22",
            "small",
            "Present, never eligible",
        ],
        [
            [
                r["scene"],
                r["room_type"],
                r["split"],
                f"{r['cells_component']}/{r['cells_total']}",
                len(r["eligible"]),
                r["eligible_hoz22"],
                r["eligible_small"],
                ", ".join(sorted(r["never_eligible"])) or "-",
            ]
            for r in doc["per_scene"]
        ],
    )
    md += ["Categories present but never eligible (scenes, by reason):", ""]
    md += _table(
        ["Category", "Hidden in a closed container", "Not visible from the component"],
        [
            [t, v.get("hidden", 0), v.get("not visible from the component", 0)]
            for t, v in doc["never_eligible"].items()
        ],
    )

    md += ["## Grid shortest paths against the NavMesh", ""]
    nav = doc["navmesh"]
    if nav is None:
        md += [f"Skipped: {doc['navmesh_skipped']}.", ""]
    else:
        g, e = nav["goal_rule"], nav["same_endpoint"]
        ends = nav["navmesh_endpoint_to_target"]
        md += [
            "Reference: AllenAct's iTHOR ObjectNav episodes (train, val and debug; "
            f"{nav['episodes_total']} episodes), whose `shortest_path_length` is AI2-THOR's "
            "NavMesh path length in metres from the start to where the target object becomes "
            "reachable for success (0 when the start already qualifies). The paths themselves "
            "show where that is: over the episodes with a path, the last point lies at a median "
            f"{_f(ends['median_m'], 2)} m (horizontally) from the target's AABB footprint, "
            f"{_f(100 * ends['share_within_reach'], 1)}% of them within {REACH} m and only "
            f"{_f(100 * ends['share_within_reach_minus_cell'], 1)}% within {REACH - 0.25} m "
            f"({ends['episodes']} episodes): a path stops as soon as the object is within about "
            f"{REACH} m, AI2-THOR's visibility distance.",
            "",
            "Grid analogue (the choice): the grid's action count L mixes rotations and moves, so "
            "the comparison uses a metric geodesic instead: Dijkstra on the 8-connected cells of "
            "the largest component (edges 0.25 m and 0.25 * sqrt(2) m; a diagonal only where "
            "both orthogonal neighbours are reachable, the MoveAhead rule) from the start cell to "
            f"the nearest cell whose horizontal distance to the target instance's AABB footprint "
            f"is at most {REACH} m (the detector's distance rule; the target instance is the "
            "metadata object of the episode's type nearest to its `target_position`). Headings "
            "and the field of view are left out because the NavMesh length has no rotations. "
            "Only episodes whose start is a cell of the component (within 1e-6 m) count.",
            "",
            "A second check, `same endpoint`, measures the geodesic to the NavMesh path's own "
            "last point (where it is a cell): it isolates the path metric (8-connected grid "
            "against any-angle NavMesh) from the goal rule.",
            "",
        ]
        skipped = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in nav["skipped"].items())
        md += _table(
            [
                "Comparison",
                "Episodes",
                "Pearson",
                "Median grid/NavMesh",
                "Mean abs diff (m)",
                "NavMesh 0 (grid > 0)",
            ],
            [
                [
                    name,
                    a["episodes"],
                    _f(a["pearson"]),
                    _f(a["median_ratio"]),
                    _f(a["mean_abs_diff_m"]),
                    f"{a['zero_navmesh']} ({a['zero_navmesh_grid_positive']})",
                ]
                for name, a in (("goal rule (headline)", g), ("same endpoint", e))
            ],
        )
        md += [
            f"Left out: {skipped}. The median ratio is over episodes with a NavMesh length "
            "above 0.",
            "",
        ]
        md += _table(
            ["Target type", "Episodes", "Pearson", "Median ratio"],
            [
                [t, v["episodes"], _f(v["pearson"]), _f(v["median_ratio"])]
                for t, v in nav["per_type"].items()
            ],
        )

    md += [
        "## Shortest path L in the committed episodes",
        "",
        f"L counts actions including the final Done; long trials have L >= {fid.LONG_TRIAL}.",
        "",
    ]
    rows = []
    for key, d in doc["l_distribution"].items():
        per_room = ", ".join(f"{r} {_f(v, 2)}" for r, v in d["share_long_per_room_type"].items())
        rows.append(
            [
                key,
                d["episodes"],
                d["min"],
                _f(d["median"], 1),
                _f(d["mean"], 2),
                d["max"],
                _f(d["share_long"]),
                per_room,
            ]
        )
    md += _table(
        [
            "File",
            "Episodes",
            "Min",
            "Median",
            "Mean",
            "Max",
            "Share L >= 5",
            "Share L >= 5 per room type",
        ],
        rows,
    )
    md += ["Histogram of L (episodes per bin; the JSON has every value):", ""]
    bins = [
        (0, 2),
        (3, 3),
        (4, 4),
        (5, 5),
        (6, 7),
        (8, 10),
        (11, 15),
        (16, 20),
        (21, 30),
        (31, 10**9),
    ]
    labels = ["<= 2"] + [
        str(a) if a == b else (f"{a}-{b}" if b < 10**9 else f">= {a}") for a, b in bins[1:]
    ]
    md += _table(
        ["File", *labels],
        [
            [key, *(sum(n for v, n in d["histogram"].items() if a <= int(v) <= b) for a, b in bins)]
            for key, d in doc["l_distribution"].items()
        ],
    )
    return "\n".join(md).rstrip() + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, help="write the figures to this file")
    parser.add_argument(
        "--doc",
        type=Path,
        default=None,
        help="write the markdown report to this file (docs/fidelity.md is the "
        "tracked one; default: no report)",
    )
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=None,
        help="only these scenes (default: all; the report then says so)",
    )
    args = parser.parse_args(argv)
    doc = compute(args.scenes)
    command = " ".join(
        [".venv/bin/python scripts/fidelity.py", *(argv if argv is not None else sys.argv[1:])]
    )
    doc["command"] = command
    written = []
    if args.doc is not None:
        atomic_write_text(args.doc, render(doc, command))
        written.append(str(args.doc))
    if args.json is not None:
        atomic_write_json(args.json, doc)
        written.append(str(args.json))
    print(
        f"recall on openable poses {_f(doc['visibility_recall_openable'], 4)}; NavMesh "
        f"Pearson {_f(doc['navmesh_path_corr'])}, median ratio "
        f"{_f(doc['navmesh_median_ratio'])}; "
        + (f"wrote {' and '.join(written)}" if written else "wrote nothing (--doc, --json)")
    )
    return doc


if __name__ == "__main__":
    main()
