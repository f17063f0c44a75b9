"""``loat-build-graphs``: build the zone graph of every scene, the room-type priors and a summary."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from loat_graph.cli.exits import run_or_exit
from loat_graph.conf.schema import register as register_schema
from loat_graph.graph import (
    FORMAT_VERSION,
    ZoneSettings,
    build_room_priors,
    build_zone_graph,
    graph_summary,
    save_graph,
    save_priors,
    save_pyg,
    settings_digest,
    settings_record,
)
from loat_graph.io import atomic_write_json
from loat_graph.scenes import (
    default_scene_file,
    load_scenes,
    scene_file_digest,
    scene_file_setting,
    use_scene_file,
)
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import World, load_world

log = logging.getLogger(__name__)


def load_worlds(cfg: DictConfig) -> list[World]:
    """Worlds of the chosen scenes of the scene file in use (``scenes=``)."""
    names = list(cfg.names) if cfg.names else None
    scenes = load_scenes(split=cfg.split, room_type=cfg.room_type, names=names)
    return [load_world(s.name) for s in tqdm(scenes, desc="worlds", disable=not cfg.progress)]


def run(cfg: DictConfig) -> dict[str, Any]:
    """Build; ``scenes=ithor`` (or null) is the data folder's scene file, else a path."""
    with use_scene_file(scene_file_setting(cfg.scenes)):
        return _run(cfg)


def _run(cfg: DictConfig) -> dict[str, Any]:
    settings: ZoneSettings = instantiate(cfg.graph)
    detector = DetectorConfig()  # the protocol's exact detector, as load_world's default
    out = Path(cfg.out)
    t0 = time.perf_counter()
    worlds = load_worlds(cfg)
    load_s = time.perf_counter() - t0
    graphs, rows, build_s = [], [], 0.0
    for world in tqdm(worlds, desc="zone graphs", disable=not cfg.progress):
        t = time.perf_counter()
        graph = build_zone_graph(world.scene, world, settings)
        dt = time.perf_counter() - t
        build_s += dt
        save_graph(graph, out / "graphs" / f"{graph.scene}.json")
        save_pyg(graph, out / "graphs" / f"{graph.scene}.pt")
        if cfg.plot:
            from loat_graph.graph.plot import plot_zone_graph

            plot_zone_graph(graph, world.scene, out / "plots" / f"{graph.scene}.png")
        graphs.append(graph)
        rows.append({**graph_summary(graph), "build_s": round(dt, 4)})
    t = time.perf_counter()
    priors = (
        build_room_priors(graphs, matching=cfg.prior_matching)
        if any(g.split == "train" for g in graphs)
        else {}
    )
    prior_s = time.perf_counter() - t
    if priors:
        save_priors(priors, out / "priors.json")
    summary = {
        "format": "loat_graph.graph_build",
        "version": FORMAT_VERSION,
        "config": OmegaConf.to_container(cfg, resolve=True),
        # What loat-train / loat-eval graphs=DIR check before using these graphs:
        "zone_settings": settings_record(settings, detector),
        "settings_digest": settings_digest(settings, detector),
        "scene_file": str(default_scene_file()),
        "scene_file_digest": scene_file_digest(),
        "n_scenes": len(graphs),
        "build_s": round(build_s, 3),
        "prior_s": round(prior_s, 3),
        "load_worlds_s": round(load_s, 3),
        "total_s": round(time.perf_counter() - t0, 3),
        "priors": {room: list(p.scenes) for room, p in priors.items()},
        "scenes": rows,
    }
    atomic_write_json(out / "summary.json", summary)
    print(
        f"{len(graphs)} zone graphs ({settings.method}, {settings.n_zones} zones, map prior "
        f"{settings.map_prior}) built in {build_s:.2f} s (+{load_s:.1f} s loading worlds); "
        f"{len(priors)} room priors; wrote {out}/"
    )
    return summary


register_schema()  # the settings' schema, from the dataclasses (loat_graph/conf/schema.py)


@hydra.main(version_base="1.3", config_path="pkg://loat_graph.conf", config_name="build_graphs")
def main(cfg: DictConfig) -> None:
    run_or_exit("loat-build-graphs", run, cfg)


if __name__ == "__main__":
    main()
