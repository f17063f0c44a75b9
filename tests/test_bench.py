"""Tests of the speed benchmarks (loat_graph/bench/speed.py, scripts/bench.py) on a tiny budget.

Timings are printed by the benchmark, never asserted here: only the keys and the counts.
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from loat_graph.bench import speed
from loat_graph.paths import REPO_ROOT
from loat_graph.scenes import get_scene
from loat_graph.sim.world import load_world

ENV_KEYS = {"scenes", "scene_load_s", "visibility_scenes", "visibility_precompute_s",
            "visibility_cached_load_s", "cold_start_from_cache_s", "single_steps", "single_step_per_s",
            "single_step_raw_per_s", "batched_8_steps", "batched_8_step_per_s", "batched_scenes"}


def _script():
    spec = importlib.util.spec_from_file_location("bench_script", REPO_ROOT / "scripts" / "bench.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_single_and_batched_env_counts():
    world = load_world("FloorPlan1")
    single = speed.bench_single_env(world, "Fridge", steps=300)
    assert single["single_steps"] == 300
    assert single["single_step_per_s"] > 0 and single["single_step_raw_per_s"] > 0
    batched = speed.bench_batched_env([world], ["Fridge"], n_envs=4, iterations=3)
    assert batched == {"batched_4_steps": 12, "batched_4_step_per_s": batched["batched_4_step_per_s"]}


def test_visibility_bench_returns_worlds_equal_to_the_cached_ones():
    scene = get_scene("FloorPlan1")
    worlds, figures = speed.bench_visibility([scene])
    assert figures["visibility_scenes"] == 1
    assert (worlds[0].visibility.instances == load_world("FloorPlan1").visibility.instances).all()


def test_bench_env_keys_on_two_scenes():
    figures = speed.bench_env(steps=200, batch_sizes=(8,), batch_iterations=2, n_scenes=2,
                              targets=["Fridge", "Toaster"])
    assert set(figures) == ENV_KEYS
    assert figures["scenes"] == 120 and figures["visibility_scenes"] == 2
    assert figures["batched_8_steps"] == 16


def test_bench_script_env_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    _script().main(["env", "--json", str(out), "--steps", "100", "--batch-sizes", "8",
                    "--batch-iterations", "2", "--scenes", "2"])
    doc = json.loads(out.read_text())
    assert doc["bench"] == "env" and ENV_KEYS <= set(doc)
    assert "single_step_per_s" in capsys.readouterr().out


def test_bench_script_registry_and_graphs_hook():
    module = _script()
    assert {"env", "graphs"} <= set(module.BENCHES)
    for name, (fn, _) in module.BENCHES.items():
        assert fn.__name__ == f"bench_{name}"
    try:
        import loat_graph.graph.bench  # noqa: F401
    except ModuleNotFoundError:
        with pytest.raises(SystemExit, match="not there yet"):
            module.main(["graphs"])
