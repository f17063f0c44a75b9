"""Latency of the robot runtime: ``Navigator.update`` + ``next_goal`` per step, measured on
recorded simulator episodes (``scripts/bench.py runtime``; docs/runtime.md)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.runtime.checkpoints import released_zone_checkpoints, untrained_checkpoint
from loat_graph.runtime.trajectory import navigator_for, record_episode


def _spread(items: list, n: int) -> list:
    if n >= len(items):
        return items
    step = len(items) / n
    return [items[int(i * step)] for i in range(n)]


def bench_runtime(
    checkpoint: str | Path | None = None,
    episodes: int = 12,
    detector: str = "realistic",
    suite: str = "small",
    split: str = "val",
) -> dict:
    """Per-step latency of ``update(pose, detections)`` + ``next_goal()`` on the poses and
    detections of ``episodes`` recorded episodes (spread over the room types), one navigator per
    scene built beforehand (its build time is reported apart).

    Args:
        checkpoint: a zone-policy checkpoint (default: the first released one that loads, else
            an untrained ``ZonePolicy`` written to a temporary folder).
        detector: ``exact``, ``realistic`` or ``harsh`` (the recorded reports).
    Returns:
        ``p50_ms``, ``p99_ms``, ``mean_ms``, ``max_ms`` over all steps, ``decision_p99_ms`` over
        the steps that ran the policy, ``steps``, ``decisions``, ``build_s_mean``,
        ``checkpoint``, ``detector``, ``episodes``.
    """
    from loat_graph.a3c.method import load_agent
    from loat_graph.sim.detector import NoiseModel
    from loat_graph.sim.visibility import DetectorConfig

    torch.set_num_threads(1)  # as the trainer's evaluation: batch-1 policy calls
    presets = {
        "exact": DetectorConfig(),
        "realistic": DetectorConfig(noise=NoiseModel()),
        "harsh": DetectorConfig(
            noise=NoiseModel(
                recall=0.85,
                half_size_deg=8.0,
                distance_drop=0.5,
                look_alike_rate=0.25,
                clutter_rate=1e-3,
                position_sigma=0.1,
                position_sigma_per_m=0.15,
            )
        ),
    }
    if detector not in presets:
        raise ValueError(f"detector={detector!r}: expected one of {sorted(presets)}")
    with tempfile.TemporaryDirectory() as tmp:
        untrained = False
        if checkpoint is None:
            released = released_zone_checkpoints()
            untrained = not released
            checkpoint = (
                released[0] if released else untrained_checkpoint(Path(tmp) / "untrained.pt")
            )
        agent = load_agent(checkpoint)
        eps = _spread(load_episodes(suite_episode_file(suite, split)), episodes)
        times, decision_times, builds = [], [], []
        n_decisions = 0
        for ep in eps:
            traj = record_episode(agent, ep, presets[detector])
            t0 = time.perf_counter()
            nav = navigator_for(traj, checkpoint)
            builds.append(time.perf_counter() - t0)
            nav.reset(traj.header["target"])
            for step in traj.steps:
                before = len(nav.decisions)
                t0 = time.perf_counter()
                nav.update(step.pose, step.detections)
                goal = nav.next_goal()
                dt = time.perf_counter() - t0
                times.append(dt)
                if len(nav.decisions) > before:
                    decision_times.append(dt)
                if goal.stop:
                    break
            n_decisions += len(nav.decisions)
    ms = np.asarray(times) * 1000.0
    dms = np.asarray(decision_times) * 1000.0
    return {
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "max_ms": float(ms.max()),
        "decision_p99_ms": float(np.percentile(dms, 99)) if len(dms) else None,
        "steps": int(len(ms)),
        "decisions": n_decisions,
        "build_s_mean": float(np.mean(builds)),
        "checkpoint": "untrained ZonePolicy (no released zone checkpoint loads)"
        if untrained
        else str(checkpoint),
        "detector": detector,
        "episodes": len(eps),
    }
