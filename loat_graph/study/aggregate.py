"""Aggregating per-episode results over seeds: means, 95% intervals, paired differences.

Per episode, a method's success and SPL are averaged over its seeds; the reported mean is that
average over episodes (= the mean of the per-seed means) and its 95% interval comes from the
clustered bootstrap of ``loat_graph.metrics`` over those seed-averaged values (scenes within
room types, then episodes). ``seed_sd`` is the standard deviation of the per-seed means.
Differences between two methods are paired on the same episodes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from loat_graph.metrics import LONG_TRIAL, EpisodeResult, clustered_bootstrap


def _table(runs: Sequence[Sequence[EpisodeResult]]) -> dict:
    ids = [r.id for r in runs[0]]
    for run in runs[1:]:
        if [r.id for r in run] != ids:
            raise ValueError("seeds of one method were evaluated on different episodes")
    meta = runs[0]
    succ = np.array([[float(r.success) for r in run] for run in runs])  # (S, E)
    spl = np.array([[r.spl for r in run] for run in runs])
    return {"meta": meta, "success": succ, "spl": spl}


def _block(t: dict, mask: np.ndarray, n_boot: int, seed: int) -> dict:
    if not mask.any():
        return {"n": 0}
    meta = [m for m, k in zip(t["meta"], mask, strict=True) if k]
    rooms, scenes = [m.room_type for m in meta], [m.scene for m in meta]
    out = {"n": int(mask.sum()), "seeds": int(t["success"].shape[0])}
    for key, arr in (("sr", t["success"]), ("spl", t["spl"])):
        per_seed = arr[:, mask].mean(1)
        per_episode = arr[:, mask].mean(0)
        out[key] = float(per_episode.mean())
        out[f"{key}_seed_sd"] = float(per_seed.std(ddof=1)) if len(per_seed) > 1 else 0.0
        out[f"{key}_ci"] = (
            clustered_bootstrap(per_episode, rooms, scenes, n_boot, seed) if n_boot else None
        )
    return out


def summarize_seeds(
    runs: Sequence[Sequence[EpisodeResult]], n_boot: int = 1000, seed: int = 0
) -> dict:
    """Summary of one method over seeds: all, long (L >= 5), per room type, seen/unseen."""
    t = _table(runs)
    meta = t["meta"]
    long_ = np.array([m.shortest_path >= LONG_TRIAL for m in meta])
    every = np.ones(len(meta), dtype=bool)

    def both(mask: np.ndarray) -> dict:
        return {"all": _block(t, mask, n_boot, seed), "long": _block(t, mask & long_, n_boot, seed)}

    out = both(every)
    rooms = np.array([m.room_type for m in meta])
    out["per_room"] = {r: both(rooms == r) for r in sorted(set(rooms))}
    seen = np.array([m.seen for m in meta])
    out["per_seen"] = {
        k: both(seen == flag)
        for k, flag in (("seen", True), ("unseen", False))
        if (seen == flag).any()
    }
    return out


def paired_seed_difference(
    a: Sequence[Sequence[EpisodeResult]],
    b: Sequence[Sequence[EpisodeResult]],
    n_boot: int = 1000,
    seed: int = 0,
) -> dict:
    """Mean of a - b (seed-averaged per episode) with intervals, for all/long and seen/unseen."""
    ta, tb = _table(a), _table(b)
    if [m.id for m in ta["meta"]] != [m.id for m in tb["meta"]]:
        raise ValueError("paired differences need both methods on the same episodes")
    meta = ta["meta"]
    rooms, scenes = np.array([m.room_type for m in meta]), np.array([m.scene for m in meta])
    long_ = np.array([m.shortest_path >= LONG_TRIAL for m in meta])
    seen = np.array([m.seen for m in meta])
    out = {}
    subsets = {"all": np.ones(len(meta), bool), "long": long_}
    if not seen.all():
        subsets.update({"seen_long": seen & long_, "unseen_long": ~seen & long_, "unseen": ~seen})
    for name, mask in subsets.items():
        if not mask.any():
            continue
        block = {"n": int(mask.sum())}
        for key in ("success", "spl"):
            d = ta[key][:, mask].mean(0) - tb[key][:, mask].mean(0)
            label = "sr" if key == "success" else "spl"
            block[label] = float(d.mean())
            block[f"{label}_ci"] = clustered_bootstrap(d, rooms[mask], scenes[mask], n_boot, seed)
        out[name] = block
    return out
