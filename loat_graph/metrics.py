"""Navigation metrics: SR and SPL (Anderson et al. 2018), long-trial subsets, clustered bootstrap.

Edge cases, as tested in tests/test_metrics.py:
- ``spl`` requires a shortest path length L >= 1 (L counts the final Done, so it is never 0 for a
  valid episode); a failed episode scores 0 whatever its length; steps below L (impossible in a
  correct simulator) are clipped by max(L, steps), so SPL never exceeds 1.
- An empty set of episodes has no SR/SPL: summaries report ``None`` and n = 0, never 0.0.
- Intervals come from a clustered bootstrap (resample scenes within each room type, then
  episodes within each drawn scene); a group with a single scene still resamples its episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

LONG_TRIAL = 5


@dataclass(frozen=True)
class EpisodeResult:
    id: str
    scene: str
    room_type: str
    target: str
    seen: bool
    shortest_path: int
    success: bool
    steps: int
    false_done: bool = False  # ended by a Done where the target was not truly visible

    @property
    def spl(self) -> float:
        return spl(self.success, self.shortest_path, self.steps)

    @staticmethod
    def of(
        episode,  # noqa: ANN001 - an EpisodeSpec (loat_graph.episodes imports this module)
        success: bool,
        steps: int,
        false_done: bool = False,
    ) -> EpisodeResult:
        """The outcome of ``episode`` (an ``EpisodeSpec``: its id, scene, room type, target,
        seen flag and shortest path) with the agent's ``success`` and ``steps``."""
        return EpisodeResult(
            episode.id,
            episode.scene,
            episode.room_type,
            episode.target,
            episode.seen,
            episode.shortest_path,
            bool(success),
            int(steps),
            false_done=bool(false_done),
        )


def training_record(env) -> dict:  # noqa: ANN001 - a GridNavEnv at the end of an episode
    """What a training worker logs of a finished episode of ``env``."""
    return {
        "success": env.success,
        "steps": env.steps,
        "spl": spl(env.success, env.shortest_path, env.steps),
        "scene": env.world.scene.name,
        "target": env.target,
    }


def spl(success: bool, shortest_path: int, steps: int) -> float:
    """Success weighted by path length for one episode: S * L / max(L, P)."""
    if shortest_path < 1:
        raise ValueError(f"shortest path length must be >= 1 (counts Done), got {shortest_path}")
    if not success:
        return 0.0
    return shortest_path / max(shortest_path, steps)


def false_done_rate(results: Sequence[EpisodeResult]) -> float | None:
    """Share of episodes that ended in a Done where the target was not truly visible (None for
    no episodes). Under the strict Done each of them failed; with the exact detector zone agents
    never issue one, a noisy detector's false reports do."""
    if not results:
        return None
    return float(np.mean([r.false_done for r in results]))


def clustered_bootstrap(
    values: np.ndarray,
    rooms: Sequence[str],
    scenes: Sequence[str],
    n_boot: int = 1000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile interval of the mean of ``values`` under a two-stage clustered bootstrap.

    Stage 1 resamples, within each room type, as many scenes as it has (with replacement);
    stage 2 resamples the episodes of every drawn scene. Paired differences between two methods
    are bootstrapped by passing the per-episode differences as ``values``.
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    rooms_a, scenes_a = np.asarray(rooms), np.asarray(scenes)
    total = np.zeros(n_boot)
    count = np.zeros(n_boot)
    for room in np.unique(rooms_a):
        in_room = rooms_a == room
        room_scenes = np.unique(scenes_a[in_room])
        groups = [values[in_room & (scenes_a == s)] for s in room_scenes]
        for _ in range(len(room_scenes)):
            chosen = rng.integers(len(room_scenes), size=n_boot)
            for s, g in enumerate(groups):
                reps = np.flatnonzero(chosen == s)
                if len(reps) == 0:
                    continue
                draws = g[rng.integers(len(g), size=(len(reps), len(g)))]
                total[reps] += draws.sum(1)
                count[reps] += len(g)
    means = total / np.maximum(count, 1)
    alpha = (1 - level) / 2
    return (float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha)))


def _block(results: Sequence[EpisodeResult], n_boot: int, seed: int) -> dict:
    if not results:
        return {"n": 0, "sr": None, "spl": None, "sr_ci": None, "spl_ci": None}
    succ = np.array([r.success for r in results], dtype=float)
    spls = np.array([r.spl for r in results])
    rooms = [r.room_type for r in results]
    scenes = [r.scene for r in results]
    return {
        "n": len(results),
        "sr": float(succ.mean()),
        "spl": float(spls.mean()),
        "sr_ci": clustered_bootstrap(succ, rooms, scenes, n_boot, seed) if n_boot else None,
        "spl_ci": clustered_bootstrap(spls, rooms, scenes, n_boot, seed) if n_boot else None,
    }


def summarize(results: Sequence[EpisodeResult], n_boot: int = 1000, seed: int = 0) -> dict:
    """SR/SPL over all episodes and long trials (L >= 5), per room type and seen/unseen.

    Returns a dict with ``sr``, ``spl``, ``sr_long``, ``spl_long``, ``n``, ``n_long`` (and their
    ``*_ci`` intervals), ``false_done_rate`` (:func:`false_done_rate`), ``per_room`` and
    ``per_seen`` breakdowns of the same keys.
    """

    def both(rs: Sequence[EpisodeResult]) -> dict:
        all_, long_ = (
            _block(rs, n_boot, seed),
            _block([r for r in rs if r.shortest_path >= LONG_TRIAL], n_boot, seed),
        )
        out = dict(all_)
        out.update(
            {
                k.replace("_ci", "") + "_long" + ("_ci" if k.endswith("_ci") else ""): v
                for k, v in long_.items()
            }
        )
        out["false_done_rate"] = false_done_rate(rs)
        return out

    out = both(results)
    out["per_room"] = {
        room: both([r for r in results if r.room_type == room])
        for room in sorted({r.room_type for r in results})
    }
    out["per_seen"] = {
        label: both([r for r in results if r.seen == flag])
        for label, flag in (("seen", True), ("unseen", False))
        if any(r.seen == flag for r in results)
    }
    return out


def paired_difference(
    a: Sequence[EpisodeResult],
    b: Sequence[EpisodeResult],
    metric: str = "spl",
    long_only: bool = False,
    n_boot: int = 1000,
    seed: int = 0,
) -> dict:
    """Mean of a - b on the same episodes (matched by id) with a clustered-bootstrap interval."""
    bi = {r.id: r for r in b}
    missing = [r.id for r in a if r.id not in bi]
    if missing:
        raise ValueError(
            f"paired difference needs the same episodes; {len(missing)} missing, e.g. {missing[:3]}"
        )
    pairs = [(r, bi[r.id]) for r in a if not long_only or r.shortest_path >= LONG_TRIAL]
    if not pairs:
        return {"n": 0, "mean": None, "ci": None}

    def val(r: EpisodeResult) -> float:
        return float(r.success) if metric == "sr" else r.spl

    diff = np.array([val(x) - val(y) for x, y in pairs])
    ci = clustered_bootstrap(
        diff, [x.room_type for x, _ in pairs], [x.scene for x, _ in pairs], n_boot, seed
    )
    return {"n": len(pairs), "mean": float(diff.mean()), "ci": ci}


def results_to_json(results: Sequence[EpisodeResult]) -> list[dict]:
    return [asdict(r) for r in results]
