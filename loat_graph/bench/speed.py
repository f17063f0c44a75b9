"""Speed of the simulator: environment steps per second, scene loading, visibility precompute.

Each function returns a flat dict of figures; timings are measured with ``time.perf_counter``
and never asserted (they depend on the machine).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from loat_graph.scenes import Scene, clear_scene_cache, load_scenes
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.vec_env import BatchGridNav
from loat_graph.sim.world import World, make_world

#: Scene and target of the single-environment benchmark (a kitchen; Fridge is eligible).
SINGLE_SCENE = "FloorPlan1"
SINGLE_TARGET = "Fridge"


def bench_single_env(world: World, target: str, steps: int, seed: int = 0) -> dict:
    """Steps/s of one GridNavEnv with uniformly random non-Done actions, resetting at episode end:
    through ``step`` (the full gymnasium API) and through ``step_raw`` (the fast path)."""
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, Action.DONE, size=steps).tolist()
    env = GridNavEnv(world, target, seed=seed)
    env.reset()
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    t_step = time.perf_counter() - t0
    env.reset()
    t0 = time.perf_counter()
    for a in actions:
        res = env.step_raw(a)
        if res.terminated or res.truncated:
            env.reset()
    t_raw = time.perf_counter() - t0
    return {
        "single_steps": steps,
        "single_step_per_s": steps / t_step,
        "single_step_raw_per_s": steps / t_raw,
    }


def bench_batched_env(
    worlds: Sequence[World], targets: Sequence[str], n_envs: int, iterations: int, seed: int = 0
) -> dict:
    """Steps/s (environment steps, N per batch step) of BatchGridNav with random non-Done actions;
    finished environments reset inside ``step`` and that time counts."""
    env = BatchGridNav(worlds, targets, n_envs, seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, Action.DONE, size=(iterations, n_envs))  # (T, N)
    env.reset()
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    dt = time.perf_counter() - t0
    return {
        f"batched_{n_envs}_steps": iterations * n_envs,
        f"batched_{n_envs}_step_per_s": iterations * n_envs / dt,
    }


def bench_scene_loading(path: str | None = None) -> tuple[list[Scene], dict]:
    """Seconds to read and validate the scene file with the process cache cleared."""
    clear_scene_cache()
    t0 = time.perf_counter()
    scenes = load_scenes(path)
    return scenes, {"scenes": len(scenes), "scene_load_s": time.perf_counter() - t0}


def bench_visibility(scenes: Sequence[Scene], repeats: int = 3) -> tuple[list[World], dict]:
    """Seconds to build every scene's world with the visibility cache bypassed (pose graph and
    visibility computed), then from the disk cache (written first if absent; the median of
    ``repeats`` loads, as other processes on the machine make single loads noisy)."""
    t0 = time.perf_counter()
    for s in scenes:
        make_world(s, use_cache=False)
    t_compute = time.perf_counter() - t0
    for s in scenes:  # make sure the cache is warm, outside the timed loops
        make_world(s)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        worlds = [make_world(s) for s in scenes]
        times.append(time.perf_counter() - t0)
    return worlds, {
        "visibility_scenes": len(scenes),
        "visibility_precompute_s": t_compute,
        "visibility_cached_load_s": float(np.median(times)),
    }


def bench_env(
    steps: int = 200_000,
    batch_sizes: Sequence[int] = (256, 4096),
    batch_iterations: int = 200,
    n_scenes: int | None = None,
    targets: Sequence[str] | None = None,
) -> dict:
    """The whole environment benchmark. ``n_scenes`` limits the scenes (tests use 2).

    The batched benchmark runs over the train scenes among them (all scenes if none) with
    ``targets`` (default: the hoz22 suite's seen targets).
    """
    scenes, out = bench_scene_loading()
    if n_scenes is not None:
        scenes = scenes[:n_scenes]
    worlds, vis = bench_visibility(scenes)
    out.update(vis)
    out["cold_start_from_cache_s"] = out["scene_load_s"] + out["visibility_cached_load_s"]
    by_name = {w.scene.name: w for w in worlds}
    single = by_name.get(SINGLE_SCENE, worlds[0])
    target = (
        SINGLE_TARGET
        if SINGLE_TARGET in single.eligible_categories()
        else single.eligible_categories()[0]
    )
    out.update(bench_single_env(single, target, steps))
    if targets is None:
        from loat_graph.suites import load_suite

        targets = load_suite("hoz22").seen
    train = [w for w in worlds if w.scene.split == "train"] or worlds
    for n in batch_sizes:
        out.update(bench_batched_env(train, targets, n, batch_iterations))
    out["batched_scenes"] = len(train)
    return out
