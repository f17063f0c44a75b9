#!/usr/bin/env python
"""Analysis (val scenes; test scenes with ``--split test``): how the pose model's zone belief of a class changes when the class
was left out of the model's fit. For every (val scene, eligible target) pair of a suite's classes,
the zone beliefs (the ``target_prior=pose_model`` scalar: the mean over a zone's poses of the
pose model's probability of seeing the target) of two pose model files, grouped by whether the
suite holds the target out of training:

- the scale: the mean over pairs of the belief's maximum and mean over the zones;
- the ranking: the mean per-pair AUC of the beliefs against which zones see the target (the
  ground truth of val scenes, read here only to score; pairs whose zones all or none see it are
  left out).

A pose model fit without the held-out classes (``python -m loat_graph.baselines.pose_belief
--suite study_holdout``) was never fit on them, as the shipped models were never fit on the
test's unseen classes; how far the two cases agree is what this measures:

    python scripts/holdout_calibration.py --model pose_holdout.pt --json docs/holdout_calibration.json

``--split test --suite small`` gives the same for the test's unseen classes on test scenes: an
analysis of why a val stand-in and the test differ, read after the choices, never one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from loat_graph.baselines.pose_belief import (  # noqa: E402
    default_pose_model_path,
    load_pose_models,
    zone_pose_belief,
)
from loat_graph.baselines.potential import rank_auc  # noqa: E402
from loat_graph.graph import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.scenes import load_scenes, vocabulary  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402


def zone_auc(belief: np.ndarray, located: np.ndarray) -> float | None:
    """The AUC of zone beliefs (K,) against which zones see the target (K,) bool; None where all
    or none do."""
    return rank_auc(belief, located) if 0 < located.sum() < len(located) else None


def summarize(rows: list[tuple[float, float, float | None]]) -> dict:
    """Mean max, mean and AUC over (max, mean, auc-or-None) rows."""
    aucs = [a for _, _, a in rows if a is not None]
    return {
        "pairs": len(rows),
        "max": float(np.mean([m for m, _, _ in rows])),
        "mean": float(np.mean([m for _, m, _ in rows])),
        "auc": float(np.mean(aucs)),
        "pairs_auc": len(aucs),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, required=True, help="the pose model file to compare")
    ap.add_argument("--base", type=Path, default=None, help="the other (default: the shipped)")
    ap.add_argument("--suite", default="study_holdout")
    ap.add_argument("--n-zones", type=int, default=16)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--scenes", type=int, default=None, help="the first N scenes only")
    ap.add_argument(
        "--split",
        choices=("val", "test"),
        default="val",
        help="whose scenes (test: an analysis of the test's unseen classes, never a choice)",
    )
    args = ap.parse_args(argv)
    suite = load_suite(args.suite)
    if not suite.unseen:
        raise SystemExit(f"--suite {args.suite}: no held-out (unseen) classes")
    files = {"base": args.base or default_pose_model_path(), "model": args.model}
    models = {k: load_pose_models(p) for k, p in files.items()}
    graphs = SceneGraphs(ZoneSettings(n_zones=args.n_zones), use_prior=True)
    vocab = vocabulary()
    held = set(suite.unseen)
    rows: dict[tuple[str, str], list] = {}
    for scene in load_scenes(split=args.split)[: args.scenes]:
        g, prior = graphs.get(scene.name)
        world = load_world(scene.name)
        beliefs = {
            k: zone_pose_belief(m.for_scene(scene.name)[0], g, prior, world)
            for k, m in models.items()
        }
        for t in world.eligible_categories():
            if t not in suite.targets:
                continue
            ti = vocab.index(t)
            located = g.full_features[:, ti] > 0  # (K,)
            group = "held_out" if t in held else "trained"
            for k, b in beliefs.items():
                p = b[:, ti]
                auc = zone_auc(p, located)
                rows.setdefault((group, k), []).append((float(p.max()), float(p.mean()), auc))
    doc = {
        "suite": args.suite,
        "split": args.split,
        "n_zones": args.n_zones,
        "files": {k: {"path": str(p), "sha256": models[k].digest} for k, p in files.items()},
        "groups": {f"{g}/{k}": summarize(r) for (g, k), r in sorted(rows.items())},
    }
    print("| classes | pose models | pairs | max belief | mean belief | zone AUC |")
    print("|---|---|---|---|---|---|")
    for name, s in doc["groups"].items():
        group, k = name.split("/")
        print(
            f"| {group} | {files[k].name} | {s['pairs']} | {s['max']:.3f} | {s['mean']:.3f} | "
            f"{s['auc']:.3f} |"
        )
    if args.json:
        atomic_write_json(args.json, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
