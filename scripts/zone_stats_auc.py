#!/usr/bin/env python
"""Analysis, not a setting: do statistics of a zone's pose beliefs beyond their mean say more
about which zones see the target?

The pose model (``loat_graph/baselines/pose_belief.py``) gives every pose of a scene a
probability of seeing the target from the map; ``target_prior=pose_model`` hands each zone the
mean over its poses. Here every zone of every (scene, eligible target) pair gets the mean, the
maximum, the mean of the top 3, the standard deviation, the share of poses above 0.5 and the log
of its pose count; the label is whether some pose of the zone sees the target (ground truth: a
label of the train scenes, and the val scenes' score). A logistic regression on each set of
statistics is fit on the train scenes (their out-of-fold beliefs, as training meets them) and
scored by the mean per-(scene, target) AUC on the val scenes, next to each statistic alone.

    python scripts/zone_stats_auc.py --zones n_zones=16 --json docs/zone_stats_auc.json

If no set beats the mean alone on val, a policy input of these statistics (a ``ZoneObs`` field)
has nothing to add that the mean does not carry.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from val_references import settings  # noqa: E402

from loat_graph.baselines import pose_belief  # noqa: E402
from loat_graph.baselines.potential import rank_auc  # noqa: E402
from loat_graph.graph.zones import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.policy.graphs import SceneGraphs  # noqa: E402
from loat_graph.scenes import load_scenes, vocabulary  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402

STATS = ("mean", "max", "top3", "std", "share>0.5", "log_poses")
#: The sets of statistics a logistic regression reads (indices into STATS).
SETS = ((0,), (0, 1), (0, 1, 3), (0, 1, 2, 3, 4), (0, 1, 2, 3, 4, 5))


def zone_statistics(p: np.ndarray) -> np.ndarray:
    """(len(STATS),) the statistics of one zone's pose probabilities ``p`` (n,), n >= 1."""
    top = np.sort(p)[-3:]
    return np.array(
        [p.mean(), top[-1], top.mean(), p.std(), (p > 0.5).mean(), np.log(len(p))], np.float64
    )


def pairs(split: str, graphs: SceneGraphs, limit: int | None = None) -> list:
    """[(stats (K', S), labels (K',))] for every (scene, eligible target) pair of ``split``
    (the first ``limit`` scenes), over the zones with poses. ``graphs``: with the room-type
    prior (``target_prior=room``), which the pose model reads."""
    models, vocab, out = pose_belief.load_pose_models(), vocabulary(), []
    for scene in load_scenes(split=split)[:limit]:
        graph, prior = graphs.get(scene.name)
        world = load_world(scene.name)
        targets = world.eligible_categories()
        cats = np.array([vocab.index(t) for t in targets], np.int64)
        model = models.for_scene(scene.name)[0]
        p = pose_belief.pose_probabilities(
            model, graph, prior, pose_belief.pose_views(graph, world), cats
        )
        zones = [z for z in range(graph.n_zones) if (graph.pose_zone == z).any()]
        for i, t in enumerate(targets):
            seen = world.goal_mask(t)
            x = np.stack([zone_statistics(p[i, graph.pose_zone == z]) for z in zones])
            y = np.array([seen[graph.pose_zone == z].any() for z in zones], np.float64)
            out.append((x, y))
    return out


def fit_logistic(x: np.ndarray, y: np.ndarray):  # noqa: ANN201 - a scoring function
    """A logistic regression of ``y`` on standardised ``x`` (L-BFGS); returns f(x) -> logits."""
    mu, sd = x.mean(0), x.std(0) + 1e-9
    xt = torch.tensor((x - mu) / sd, dtype=torch.float64)
    yt = torch.tensor(y, dtype=torch.float64)
    w = torch.zeros(x.shape[1], dtype=torch.float64, requires_grad=True)
    b = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w, b], max_iter=200)

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(xt @ w + b, yt)
        loss.backward()
        return loss

    opt.step(closure)
    w_, b_ = w.detach().numpy(), float(b.detach())
    return lambda z: ((z - mu) / sd) @ w_ + b_


def mean_auc(score, data: list) -> tuple[float, int]:  # noqa: ANN001 - (K, S) -> (K,)
    """The mean AUC over the pairs with both labels, and their count."""
    aucs = [rank_auc(score(x), y) for x, y in data if 0 < y.sum() < len(y)]
    return float(np.mean(aucs)), len(aucs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--zones", nargs="*", default=[], help="ZoneSettings KEY=VALUE, e.g. n_zones=16"
    )
    ap.add_argument("--limit-scenes", type=int, default=None, help="first N scenes per split")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    t0 = time.time()
    # the room-type prior matched to the zones: the pose model's own input
    graphs = SceneGraphs(ZoneSettings(**settings(args.zones)))
    train, val = (pairs(s, graphs, args.limit_scenes) for s in ("train", "val"))
    rows = []
    for i, name in enumerate(STATS):
        auc, n = mean_auc(lambda x, i=i: x[:, i], val)
        rows.append({"features": [name], "fit": False, "val_auc": auc, "val_pairs": n})
    x = np.concatenate([a for a, _ in train])
    y = np.concatenate([b for _, b in train])
    for cols in SETS:
        f = fit_logistic(x[:, cols], y)
        row = {"features": [STATS[c] for c in cols], "fit": True}
        row["train_auc"] = mean_auc(lambda z, f=f, cols=cols: f(z[:, cols]), train)[0]
        row["val_auc"], row["val_pairs"] = mean_auc(lambda z, f=f, cols=cols: f(z[:, cols]), val)
        rows.append(row)
    print("| zone statistics | fit on train | train AUC | val AUC |")
    print("|---|---|---|---|")
    for r in rows:
        tr = f"{r['train_auc']:.4f}" if r["fit"] else ""
        fit = "logistic regression" if r["fit"] else "alone"
        print(f"| {', '.join(r['features'])} | {fit} | {tr} | {r['val_auc']:.4f} |")
    print(f"({rows[0]['val_pairs']} val pairs, {time.time() - t0:.0f} s)")
    if args.json:
        atomic_write_json(args.json, {"zones": args.zones, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
