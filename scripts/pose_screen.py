#!/usr/bin/env python
"""Analysis, not a setting: the val SPL of the rules that read the pose-model zone belief when
that belief is built another way. Two knobs:

- ``--aggregate mean|max|topK``: a zone's belief is the mean (the package's, ``zone_means``), the
  maximum, or the mean of the K highest of the pose model's probabilities over its poses;
- ``--per-scene N`` / ``--epochs E`` / ``--seed S``: fit a new pose model on N poses drawn per
  train scene (the shipped one: 120, 200 epochs, seed 0) and read it instead of the shipped one
  (``--model FILE`` keeps it; an existing FILE is reused).

Only val scenes are scored, which read the pose models' ``full`` model, so a new model is fit
once, without the out-of-fold ones (a train scene's belief from it would be in-fold: this is why
no untrained policy is scored here). The rules run as ``scripts/val_references.py`` runs them,
on the same 1000 val episodes:

    python scripts/pose_screen.py --aggregate max -- --out /tmp/max.json \\
        --zones n_zones=16 --walk-goal pose_model --rules potential_pose potential_searched

Everything after ``--`` goes to ``val_references.py`` (``--target-prior pose_model`` and no
``--affinities`` are added). The beliefs are cached under their own name, apart from the
package's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import val_references  # noqa: E402

from loat_graph.baselines import pose_belief  # noqa: E402


def aggregate(kind: str):  # noqa: ANN201 - the zone_means replacement
    """A ``zone_means``-shaped function, (..., P) pose values -> (..., K), for ``kind``."""
    if kind == "mean":
        return pose_belief.zone_means
    if kind != "max" and not (kind.startswith("top") and kind[3:].isdigit() and int(kind[3:]) > 0):
        raise SystemExit(f"--aggregate {kind!r}: expected mean, max or topK (K >= 1)")
    k = 1 if kind == "max" else int(kind[3:])

    def zone_top(graph, p: np.ndarray) -> np.ndarray:  # noqa: ANN001 - ZoneGraph
        p = np.asarray(p)
        out = np.empty((*p.shape[:-1], graph.n_zones), np.float64)
        for z in range(graph.n_zones):
            out[..., z] = np.sort(p[..., graph.pose_zone == z], -1)[..., -k:].mean(-1)
        return out

    return zone_top


def main() -> int:
    argv = sys.argv[1:]
    rest = argv[argv.index("--") + 1 :] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--aggregate", default="mean")
    ap.add_argument("--per-scene", type=int, default=None)
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="of the new pose model's fit and draws")
    ap.add_argument("--model", type=Path, default=None, help="where a new pose model is kept")
    args = ap.parse_args(own)
    pose_belief.zone_means = aggregate(args.aggregate)
    if args.aggregate != "mean":
        cache_path = pose_belief._cache_path
        pose_belief._cache_path = lambda kind, *a, **k: cache_path(
            f"{kind}-{args.aggregate}", *a, **k
        )
    if args.per_scene is not None:
        if args.model is None:
            raise SystemExit("--per-scene needs --model FILE (where the new pose model is kept)")
        if not args.model.exists():
            t0 = time.time()
            full, meta = pose_belief.train_pose_model(args.epochs, args.per_scene, args.seed)
            meta["seconds"] = round(time.time() - t0, 1)
            meta["note"] = "scripts/pose_screen.py: full model only, for val and test scenes"
            folds = pose_belief.fold_assignment(3)
            pose_belief.save_pose_models(full, [full] * 3, folds, args.model, meta)
            print(json.dumps(meta), flush=True)
        pose_belief.default_pose_model_path = lambda: args.model
    val_references.main([*rest, "--target-prior", "pose_model", "--affinities"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
