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

``--train --model FILE -- <loat-train overrides>`` trains a policy reading FILE's pose models
instead (a file with out-of-fold models, as ``python -m loat_graph.baselines.pose_belief --out
FILE --per-scene N`` writes), for a val comparison with the rules above; the run folder records
the file in ``pose_model.json``. Its checkpoints read the shipped models when evaluated by
``loat-eval``, so such a run is scored by its own validation only.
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
from loat_graph.io import atomic_write_json  # noqa: E402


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
    ap.add_argument(
        "--model",
        type=Path,
        default=None,
        help="the pose model file read instead of the shipped one (with --per-scene: where the "
        "new one is kept; an existing file is reused)",
    )
    ap.add_argument(
        "--train",
        action="store_true",
        help="run loat-train with the arguments after -- instead of val_references.py, reading "
        "--model's pose models (a file with out-of-fold models)",
    )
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
            meta["note"] = FULL_ONLY
            folds = pose_belief.fold_assignment(3)
            pose_belief.save_pose_models(full, [full] * 3, folds, args.model, meta)
            print(json.dumps(meta), flush=True)
    if args.model is not None:
        if not args.model.exists():
            raise SystemExit(f"--model {args.model}: no such file (--per-scene N fits one there)")
        pose_belief.default_pose_model_path = lambda: args.model
    if args.train:
        return train(args.model, rest)
    val_references.main([*rest, "--target-prior", "pose_model", "--affinities"])
    if args.model is not None:  # the figures say which pose models they read
        out = argparse.ArgumentParser(add_help=False)
        out.add_argument("--out", type=Path)
        out = out.parse_known_args(rest)[0].out  # val_references.py requires it
        if out is not None and out.exists():
            atomic_write_json(
                out, {**json.loads(out.read_text()), "pose_model": pose_model_record(args.model)}
            )
    return 0


#: ``meta["note"]`` of a file this script fit: its fold models are the full one.
FULL_ONLY = "scripts/pose_screen.py: full model only, for val and test scenes"


def train(model: Path | None, overrides: list[str]) -> int:
    """``loat-train`` with the overrides (``target_prior=pose_model`` and/or
    ``walk_goal=pose_model`` among them) reading the pose models of ``model``; the run folder
    gets ``pose_model.json`` naming the file and its sha256, since neither the run's config nor
    its checkpoints record which pose models it read. The train scenes need the file's
    out-of-fold models: a full-only file (``--per-scene`` here) is refused."""
    if model is None:
        raise SystemExit("--train needs --model FILE (a pose model file with out-of-fold models)")
    if pose_belief.load_pose_models(model).meta.get("note") == FULL_ONLY:
        raise SystemExit(
            f"--model {model}: its fold models are the full model (fit by --per-scene here), so "
            "train scenes would read in-fold beliefs; fit it with python -m "
            "loat_graph.baselines.pose_belief --out FILE --per-scene N"
        )
    out = [kv.split("=", 1)[1] for kv in overrides if kv.startswith("out_dir=")]
    if not out:
        raise SystemExit("--train: give the run's out_dir=DIR after --")
    Path(out[-1]).mkdir(parents=True, exist_ok=True)
    atomic_write_json(Path(out[-1]) / "pose_model.json", pose_model_record(model))
    from loat_graph.cli import train as train_cli

    sys.argv = ["loat-train", *overrides]
    train_cli.main()
    return 0


def pose_model_record(model: Path) -> dict:
    """Which pose models a result read: the file, its sha256 and the fit's meta."""
    models = pose_belief.load_pose_models(model)
    return {"path": str(model.resolve()), "sha256": models.digest, "meta": models.meta}


if __name__ == "__main__":
    raise SystemExit(main())
