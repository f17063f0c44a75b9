#!/usr/bin/env python
"""Where is the target? How well a zone policy's target-location head (``model.locate_head``,
trained by ``algo.aux_coef``) and the supervised potential model (``agent=potential``'s, PONI
style) rank the zones of new rooms, on the same decisions.

For each episode of a split (default: `small` val), the first decision's inputs (the map prior
and the detections at the start pose, ``VecZoneEnv.batch``) go to both models; each scores every
valid zone, and the label is whether some pose of the zone sees the target (ground truth,
``ZoneTables.located``). Printed: the AUC of each over all (episode, zone) pairs, and the mean
per-episode AUC.

    python scripts/locate_auc.py --checkpoint RUN/best.pt [--suite small --split val]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.a3c.config import RunConfig  # noqa: E402
from loat_graph.a3c.zone_method import run_tables  # noqa: E402
from loat_graph.baselines.potential import load_potential, rank_auc  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import episode_seed  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.policy.checkpoint import read_checkpoint  # noqa: E402
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402


def first_decisions(episodes, tables: ZoneTables):
    """The first decision's ZoneBatch of every episode and its (N, K) labels."""
    env = VecZoneEnv(tables, len(episodes))
    for i, e in enumerate(episodes):
        pid = tables.worlds[tables.index[e.scene]].graph.pose_id(e.start)
        env.reset_one(i, e.scene, e.target, pid, e.shortest_path, seed=episode_seed(0, e.id))
    return env.batch(), env.located()


def scores(checkpoint: str | Path, batch, potential_path: str | None = None, room_batch=None):
    """(N, K) logits of the checkpoint's location head (on ``batch``, built with the run's own
    ``target_prior``) and of the potential model (on ``room_batch``, the room-prior inputs it
    was trained on; ``batch`` when None)."""
    from loat_graph.a3c.zone_method import ZoneMethod

    model = ZoneMethod.model_from_checkpoint(read_checkpoint(checkpoint)).eval()
    room_batch = batch if room_batch is None else room_batch
    if model.locate is None:
        raise SystemExit(f"{checkpoint}: the policy has no location head (model.locate_head)")
    with torch.no_grad():
        x = model._encode(batch, model.initial_hidden(batch.target.shape[0])[0])[0]
        head = model._locate(x)
        pot = load_potential(potential_path)(
            room_batch.features, room_batch.present, room_batch.target, room_batch.scalars[..., 3]
        )
    return head.numpy(), pot.numpy()


def aucs(score: np.ndarray, labels: np.ndarray, valid: np.ndarray) -> dict:
    per = [
        rank_auc(score[i][valid[i]], labels[i][valid[i]].astype(float))
        for i in range(len(score))
        if 0 < labels[i][valid[i]].sum() < valid[i].sum()
    ]
    return {
        "auc": rank_auc(score[valid], labels[valid].astype(float)),
        "mean_episode_auc": float(np.mean(per)),
        "episodes_with_both_labels": len(per),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True, help="a zone policy with model.locate_head")
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="val", choices=["val", "test"])
    ap.add_argument("--limit", type=int, default=None, help="first N episodes")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    episodes = load_episodes(suite_episode_file(args.suite, args.split))[: args.limit]
    worlds = [load_world(n) for n in sorted({e.scene for e in episodes})]
    # the head reads the run's own inputs (as load_agent builds them), the potential model the
    # room prior it was trained on
    cfg = RunConfig.from_dict(read_checkpoint(args.checkpoint)["config"])
    prior = cfg.target_prior
    batch, labels = first_decisions(episodes, run_tables(cfg, worlds))
    room_batch = batch
    if prior != "room":  # the same zones and walk goals, with the room prior
        room_batch = first_decisions(episodes, run_tables(cfg, worlds, target_prior="room"))[0]
    head, pot = scores(args.checkpoint, batch, room_batch=room_batch)
    valid = batch.valid.numpy()
    out = {
        "checkpoint": str(args.checkpoint),
        "target_prior": prior,
        "suite": args.suite,
        "split": args.split,
        "episodes": len(episodes),
        "zones_labelled": int(valid.sum()),
        "positive_share": float(labels[valid].mean()),
        "policy_head": aucs(head, labels, valid),
        "potential_model": aucs(pot, labels, valid),
    }
    for name in ("policy_head", "potential_model"):
        r = out[name]
        print(
            f"{name:16s} AUC {r['auc']:.3f}  mean per-episode AUC {r['mean_episode_auc']:.3f} "
            f"({r['episodes_with_both_labels']} episodes)"
        )
    print(
        f"{out['episodes']} episodes, {out['zones_labelled']} zones, {out['positive_share']:.3f} positive"
    )
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
