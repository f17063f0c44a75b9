#!/usr/bin/env python
"""Analysis: the paired difference of two groups (``scripts/paired_test.py``'s sources and
statistics) within bins of how well the pose model ranks the zones of each episode's (scene,
target) pair: the AUC of the pair's zone beliefs (the ``target_prior=pose_model`` scalar) against
which zones see the target, the ground truth of the episodes' scenes, read only to bin. It asks
whether a learned policy's lead over a rule that reads the belief grows where the belief is
poor, on trained classes as well as held-out ones (docs/training.md, "Fourteenth sweep"):

    python scripts/belief_bins.py --split val --held-out study_holdout --pose-model FILE \\
        --json docs/belief_bins_val.json hoz=RUN0,RUN1,RUN2 \\
        potential_pose=agent:potential_pose+walk_goal=pose_model+agent.settings.n_zones=16

Pairs whose zones all or none see the target have no AUC and are left out; ``--bins`` gives
the AUC edges (default 0.7 and 0.85). The outcomes are paired_test.py's, read from its caches.

``--by entropy`` bins by a quantity an agent could read instead: the normalised entropy of the
pair's zone beliefs (1: flat over the zones, 0: on one zone), computed from the belief alone,
with no ground truth. Where a difference does not change sign across its bins, no gate on it
between the two groups (the learned policy where the belief is flat, the rule elsewhere) can
beat the better of them, which is what its val screen asks (docs/training.md, "Fourteenth
sweep").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import paired_test  # noqa: E402
from holdout_calibration import zone_auc  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from loat_graph.baselines.pose_belief import load_pose_models, zone_pose_belief  # noqa: E402
from loat_graph.graph import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.scenes import vocabulary  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402
from loat_graph.study.aggregate import paired_seed_difference  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402


def belief_entropy(belief: np.ndarray) -> float:
    """The entropy of zone beliefs (K,) normalised to sum 1, over log K: 1 where they are equal,
    0 where one zone holds them all (1 where all are 0: nothing to rank by)."""
    total = belief.sum()
    if total <= 0:
        return 1.0
    p = belief[belief > 0] / total
    return float(-(p * np.log(p)).sum() / np.log(len(belief)))


def pair_values(pairs: set[tuple[str, str]], n_zones: int) -> dict[str, dict]:
    """For each (scene, target) pair, from one pose-model belief per scene: ``"auc"`` -> the
    zone AUC of the belief (NaN where undefined), ``"entropy"`` -> its normalised entropy
    (``belief_entropy``)."""
    models, vocab = load_pose_models(), vocabulary()
    graphs = SceneGraphs(ZoneSettings(n_zones=n_zones), use_prior=True)
    out: dict[str, dict] = {"auc": {}, "entropy": {}}
    for scene in sorted({s for s, _ in pairs}):
        g, prior = graphs.get(scene)
        belief = zone_pose_belief(models.for_scene(scene)[0], g, prior, load_world(scene))
        for s, t in pairs:
            if s == scene:
                ti = vocab.index(t)
                out["entropy"][(s, t)] = belief_entropy(belief[:, ti])
                auc = zone_auc(belief[:, ti], g.full_features[:, ti] > 0)
                out["auc"][(s, t)] = float("nan") if auc is None else auc
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("groups", nargs=2, help="NAME=SOURCE[,SOURCE...] (first minus second)")
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", choices=("test", "val"), default="val")
    ap.add_argument("--held-out", default=None)
    ap.add_argument("--pose-model", type=Path, default=None)
    ap.add_argument("--cache", type=Path, default=Path("runs") / "paired_test")
    ap.add_argument("--n-zones", type=int, default=16)
    ap.add_argument("--by", choices=("auc", "entropy"), default="auc", help="what to bin by")
    ap.add_argument("--bins", type=float, nargs="+", default=None, help="edges in (0, 1)")
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--limit", type=int, default=None, help="first N episodes (not kept)")
    args = ap.parse_args(argv)
    if args.held_out and args.split != "val":
        raise SystemExit("--held-out marks val episodes: give --split val")
    if args.bins is None:
        args.bins = [0.7, 0.85] if args.by == "auc" else [0.92, 0.96]
    if sorted(args.bins) != args.bins or not all(0 < b < 1 for b in args.bins):
        raise SystemExit(f"--bins {args.bins}: expected increasing edges inside (0, 1)")
    cache = args.cache
    if args.pose_model:
        cache = paired_test.pose_model_cache(cache, paired_test.use_pose_model(args.pose_model))
    held = load_suite(args.held_out).unseen if args.held_out else ()
    (na, sa), (nb, sb) = (paired_test.parse_group(g) for g in args.groups)
    runs = [
        [
            paired_test.mark_held_out(
                paired_test.outcomes(s, args.suite, cache, args.limit, args.split), held
            )
            for s in src
        ]
        for src in (sa, sb)
    ]
    episodes = runs[0][0]
    values = pair_values({(r.scene, r.target) for r in episodes}, args.n_zones)
    value, truth = values[args.by], values["auc"]
    edges = [0.0, *args.bins, 1.0 + 1e-9]
    doc: dict = {"groups": {na: sa, nb: sb}, "split": args.split, "held_out": list(held)}
    doc["by"] = args.by
    doc["bins"] = {}
    label = "zone AUC" if args.by == "auc" else "belief entropy"
    print(f"| {label} | long trials | {na} - {nb}, SPL | seen long | unseen long |")
    print("|---|---|---|---|---|")
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        keep = np.array([lo <= value[(r.scene, r.target)] < hi for r in episodes])
        if not keep.any():
            continue
        sub = [[[r for r, k in zip(seed, keep, strict=True) if k] for seed in g] for g in runs]
        d = paired_seed_difference(*sub, n_boot=args.n_boot)
        name = f"[{lo:.2f}, {min(hi, 1.0):.2f}{']' if hi > 1 else ')'}"
        doc["bins"][name] = d

        def cell(part: str, d=d) -> str:
            if part not in d:
                return "-"
            b, ci = d[part], d[part]["spl_ci"]
            return f"{100 * b['spl']:+.1f} [{100 * ci[0]:+.1f}, {100 * ci[1]:+.1f}] ({b['n']})"

        n_long = d["long"]["n"] if "long" in d else 0
        print(
            f"| {name} | {n_long} | {cell('long')} | {cell('seen_long')} | {cell('unseen_long')} |"
        )
    if args.by == "auc":
        doc["pairs_without_auc"] = int(sum(np.isnan(v) for v in value.values()))
    else:  # how well the entropy stands in for the ranking, over the episodes (ground truth)
        x = np.array([[value[(r.scene, r.target)], truth[(r.scene, r.target)]] for r in episodes])
        x = x[~np.isnan(x[:, 1])]
        rho = float(spearmanr(x[:, 0], x[:, 1]).statistic)
        doc["rank_correlation_with_auc"] = rho
        print(
            f"rank correlation of the entropy with the zone AUC over {len(x)} episodes: {rho:+.2f}"
        )
    if args.json:
        atomic_write_json(args.json, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
