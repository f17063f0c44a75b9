"""Timing of zone-graph building over every scene (wired to ``scripts/bench.py graphs``)."""

from __future__ import annotations

import time
from typing import Any

from loat_graph.graph.prior import build_room_priors
from loat_graph.graph.zones import ZoneSettings, build_zone_graph
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import load_world


def bench_graphs(
    n_zones: int = 8,
    map_prior: str = "landmarks",
    methods: tuple[str, ...] = ("position", "hoz"),
    repeat: int = 1,
) -> dict[str, Any]:
    """Build every committed scene's zone graph and print the figures.

    Loading the worlds (visibility from the disk cache under ``.cache/``, computed on a first run)
    is timed apart from building, which is what the < 30 s target is about. Returns seconds per
    method: the best of ``repeat`` runs over all scenes, and the room priors.
    """
    t = time.perf_counter()
    worlds = [load_world(s.name) for s in load_scenes()]
    out: dict[str, Any] = {
        "n_scenes": len(worlds),
        "n_zones": n_zones,
        "map_prior": map_prior,
        "load_worlds_s": round(time.perf_counter() - t, 3),
    }
    print(f"loaded {len(worlds)} worlds in {out['load_worlds_s']:.2f} s")
    for method in methods:
        best = float("inf")
        for _ in range(repeat):
            t = time.perf_counter()
            settings = ZoneSettings(n_zones=n_zones, map_prior=map_prior, method=method)
            graphs = [build_zone_graph(w.scene, w, settings) for w in worlds]
            best = min(best, time.perf_counter() - t)
        t = time.perf_counter()
        build_room_priors(graphs)
        prior_s = time.perf_counter() - t
        out[method] = {
            "build_s": round(best, 3),
            "per_scene_ms": round(1000 * best / len(worlds), 2),
            "priors_s": round(prior_s, 3),
        }
        print(
            f"{method:>8}: {len(worlds)} scenes in {best:.2f} s "
            f"({out[method]['per_scene_ms']:.1f} ms/scene), priors {prior_s:.2f} s"
        )
    return out
