#!/usr/bin/env python
"""LOAT's Fig. 4 made quantitative: where E.A. alone, G.A. alone and LOAT put their affinity mass
for targets never trained on.

For every test scene and every unseen category of the suite that is present and eligible there,
each method's distribution over the map's objects (the categories the ``landmarks`` mapping run
records in the scene) is read out of the policy at an episode's start (zero LSTM state, start
context). Scored against the object types with an instance within ``--radius`` m (horizontal
AABB distance) of a real instance of the target: the probability mass on them and the top-1 hit
rate, averaged over (scene, target) pairs that have at least one such type in the map.

    python scripts/unseen_affinities.py --ea runs/loat_stage1/best.pt --ga runs/hoz_ga/best.pt \\
        --loat runs/loat_stage2/best.pt --json unseen.json --out-md unseen.md --plots docs/img/unseen

``--ga`` is optional: G.A. needs no training (gamma = 1), so without it the relevance table is
used directly. ``--ea`` and ``--loat`` may be left out too (their rows are then missing).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from loat_graph.a3c.method import load_agent
from loat_graph.baselines import llm_relevance
from loat_graph.baselines.affinities import (
    map_objects,
    near_target,
    policy_affinities,
    start_observation,
    table_affinity,
)
from loat_graph.graph import ZoneSettings
from loat_graph.io import atomic_write_json, atomic_write_text
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import load_scenes, vocabulary
from loat_graph.sim.world import load_world
from loat_graph.suites import load_suite
from loat_graph.viz import plot_affinities

KINDS = {"ea": "E.A.", "ga": "G.A.", "loat": "LOAT"}


def load_policy(path: str, kind: str):  # noqa: ANN201 - ZonePolicy
    agent = load_agent(path)
    if not isinstance(agent, PolicyAgent):
        raise ValueError(f"--{kind} {path}: not a zone-policy checkpoint ({type(agent).__name__})")
    mode = agent.policy.affinity_mode
    if mode != kind:
        raise ValueError(
            f"--{kind} {path}: the checkpoint's policy has affinity={mode!r}, "
            f"expected {kind!r} (E.A.: experiment=hoz_ea or loat_stage1; G.A.: "
            "hoz_ga; LOAT: loat_stage2)"
        )
    return agent.policy


def score(dist: np.ndarray, present: np.ndarray, near: np.ndarray) -> tuple[float, float]:
    """(mass on near types, top-1 hit: whether the most likely present type is near; with tied
    maxima, the share of near ones among them, i.e. a uniform tie-break)."""
    top = present & np.isclose(dist, dist[present].max(), rtol=0, atol=1e-7)
    return float(dist[near & present].sum()), float(near[top].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--ea", help="an E.A. checkpoint (affinity=ea)")
    ap.add_argument("--ga", help="a G.A. checkpoint (affinity=ga); default: the relevance table")
    ap.add_argument("--loat", help="a LOAT checkpoint (affinity=loat)")
    ap.add_argument("--json", required=True, help="per-pair results and the summary")
    ap.add_argument("--out-md", required=True, help="the summary as a Markdown table")
    ap.add_argument("--plots", default=None, help="directory for a few example bar plots")
    ap.add_argument("--n-plots", type=int, default=4)
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="test")
    ap.add_argument("--radius", type=float, default=1.5, help="metres; 'near the target'")
    args = ap.parse_args()

    policies = {k: load_policy(getattr(args, k), k) for k in KINDS if getattr(args, k)}
    vocab = vocabulary()
    relevance = None if "ga" in policies else llm_relevance(vocab)
    suite = load_suite(args.suite)
    graphs = SceneGraphs(ZoneSettings(map_prior="landmarks"), use_prior=False)
    methods = ["uniform", *(KINDS[k] for k in ("ea", "ga", "loat") if k in policies or (k == "ga"))]

    pairs = []
    for scene in load_scenes(split=args.split):
        world = load_world(scene.name)
        eligible = set(world.eligible_categories())
        graph, _ = graphs.get(scene.name)
        present = map_objects(graph)  # (V,)
        for target in suite.unseen:
            if target not in eligible:
                continue
            t = vocab.index(target)
            near = near_target(scene, target, vocab, args.radius) & present
            dists = {"uniform": present / max(present.sum(), 1)}
            gamma = None
            obs = start_observation(graph, t, present)
            for kind, policy in policies.items():
                out = policy_affinities(policy, obs, graph)
                dists[KINDS[kind]] = out["fused"]
                gamma = out["gamma"] if kind == "loat" else gamma
            if relevance is not None:
                dists["G.A."] = table_affinity(relevance[t], present)
            row = {
                "scene": scene.name,
                "room_type": scene.room_type,
                "target": target,
                "n_objects": int(present.sum()),
                "near": [vocab[i] for i in np.flatnonzero(near)],
                "loat_gamma": gamma,
                "dists": dists,
            }
            for m in methods:
                row[m] = dict(zip(("mass", "top1"), score(dists[m], present, near), strict=True))
            pairs.append(row)

    scored = [p for p in pairs if p["near"]]

    def summary(rows: list[dict]) -> dict:
        return {
            m: {
                "mass": float(np.mean([r[m]["mass"] for r in rows])) if rows else None,
                "top1": float(np.mean([r[m]["top1"] for r in rows])) if rows else None,
            }
            for m in methods
        } | {"n": len(rows)}

    by_target: dict[str, list[dict]] = defaultdict(list)
    by_room: dict[str, list[dict]] = defaultdict(list)
    for r in scored:
        by_target[r["target"]].append(r)
        by_room[r["room_type"]].append(r)
    report = {
        "suite": args.suite,
        "split": args.split,
        "radius": args.radius,
        "checkpoints": {k: getattr(args, k) for k in KINDS},
        "ga_source": "checkpoint" if "ga" in policies else "relevance table",
        "n_pairs": len(pairs),
        "n_scored": len(scored),
        "overall": summary(scored),
        "per_target": {t: summary(v) for t, v in sorted(by_target.items())},
        "per_room": {t: summary(v) for t, v in by_room.items()},
        "pairs": [{k: v for k, v in p.items() if k != "dists"} for p in pairs],
    }
    atomic_write_json(args.json, report)

    lines = [
        f"Unseen targets of `{args.suite}` on {args.split} scenes: {len(scored)} (scene, "
        f"target) pairs with an object type within {args.radius} m of the target in the map "
        f"(of {len(pairs)} pairs). G.A. from the {report['ga_source']}.",
        "",
        "| method | mass on near types | top-1 near |",
        "|---|---|---|",
    ]
    for m in methods:
        s = report["overall"][m]
        if s["mass"] is not None:
            lines.append(f"| {m} | {s['mass']:.3f} | {s['top1']:.3f} |")
    lines += [
        "",
        "Mass on near types per target:",
        "",
        "| target | n | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for t, s in report["per_target"].items():
        lines.append(
            f"| {t} | {s['n']} | " + " | ".join(f"{s[m]['mass']:.3f}" for m in methods) + " |"
        )
    text = "\n".join(lines) + "\n"
    atomic_write_text(args.out_md, text)
    print(text)

    if args.plots:
        for p in scored[: args.n_plots]:
            t = vocab.index(p["target"])
            near = np.zeros(len(vocab), bool)
            near[[vocab.index(n) for n in p["near"]]] = True
            present = p["dists"]["uniform"] > 0
            shown = {m: p["dists"][m] for m in methods if m != "uniform"}
            path = Path(args.plots) / f"{p['scene']}-{p['target']}.png"
            plot_affinities(
                vocab,
                present,
                shown,
                vocab[t],
                near,
                path=path,
                title=f"{p['target']} (unseen) in {p['scene']}: affinities over the "
                "map's objects (* within "
                f"{args.radius} m)",
            )
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
