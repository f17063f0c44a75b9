"""Tests of the speed benchmarks (loat_graph/bench/speed.py, scripts/bench.py) on a tiny budget.

Timings are printed by the benchmark, never asserted here: only the keys and the counts.
"""

from __future__ import annotations

import json

import pytest

from loat_graph.a3c.sync import PHASES
from loat_graph.bench import speed
from loat_graph.scenes import get_scene
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.vec_env import BatchGridNav
from loat_graph.sim.world import load_world
from tests.scripts import load_script

ENV_KEYS = {
    "scenes",
    "scene_load_s",
    "visibility_scenes",
    "visibility_precompute_s",
    "visibility_cached_load_s",
    "cold_start_from_cache_s",
    "single_steps",
    "single_step_per_s",
    "single_step_raw_per_s",
    "batched_8_steps",
    "batched_8_step_per_s",
    "batched_scenes",
}


def _script():
    return load_script("bench")


class FakeClock:
    """``time.perf_counter`` advancing 0.25 s per call: the rates become exact numbers."""

    def __init__(self) -> None:
        self.t = 0.0

    def perf_counter(self) -> float:
        self.t += 0.25
        return self.t


def _count_calls(monkeypatch, cls, name: str) -> list[int]:
    calls = []
    real = getattr(cls, name)

    def counted(self, *args, **kwargs):
        calls.append(1)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, counted)
    return calls


def test_single_env_steps_and_rates(monkeypatch):
    world = load_world("FloorPlan1")
    step = _count_calls(monkeypatch, GridNavEnv, "step")
    raw = _count_calls(monkeypatch, GridNavEnv, "step_raw")
    monkeypatch.setattr(speed, "time", FakeClock())
    single = speed.bench_single_env(world, "Fridge", steps=300)
    # 300 steps through step() (each also calls step_raw), then 300 through step_raw alone,
    # each loop timed over one 0.25 s tick of the fake clock
    assert len(step) == 300 and len(raw) == 600
    assert single == {
        "single_steps": 300,
        "single_step_per_s": 1200.0,
        "single_step_raw_per_s": 1200.0,
    }


def test_batched_env_steps_and_rate(monkeypatch):
    world = load_world("FloorPlan1")
    sizes = []
    real = BatchGridNav.step

    def step(self, actions):
        sizes.append(len(actions))
        return real(self, actions)

    monkeypatch.setattr(BatchGridNav, "step", step)
    monkeypatch.setattr(speed, "time", FakeClock())
    batched = speed.bench_batched_env([world], ["Fridge"], n_envs=4, iterations=3)
    assert sizes == [4, 4, 4]  # 3 batch steps of 4 environments, one timed 0.25 s span
    assert batched == {"batched_4_steps": 12, "batched_4_step_per_s": 48.0}


def test_visibility_bench_returns_worlds_equal_to_the_cached_ones():
    scene = get_scene("FloorPlan1")
    worlds, figures = speed.bench_visibility([scene])
    assert figures["visibility_scenes"] == 1
    assert (worlds[0].visibility.instances == load_world("FloorPlan1").visibility.instances).all()


def test_bench_env_keys_on_two_scenes():
    figures = speed.bench_env(
        steps=200, batch_sizes=(8,), batch_iterations=2, n_scenes=2, targets=["Fridge", "Toaster"]
    )
    assert set(figures) == ENV_KEYS
    assert figures["scenes"] == 120 and figures["visibility_scenes"] == 2
    assert figures["batched_8_steps"] == 16


def test_bench_script_env_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    _script().main(
        [
            "env",
            "--json",
            str(out),
            "--steps",
            "100",
            "--batch-sizes",
            "8",
            "--batch-iterations",
            "2",
            "--scenes",
            "2",
        ]
    )
    doc = json.loads(out.read_text())
    assert doc["bench"] == "env" and ENV_KEYS <= set(doc)
    assert "single_step_per_s" in capsys.readouterr().out


def test_bench_script_registry_and_graphs_hook(tmp_path, monkeypatch):
    module = _script()
    assert {"env", "graphs", "train", "policy"} <= set(module.BENCHES)
    for name, (fn, _) in module.BENCHES.items():
        assert fn.__name__ == f"bench_{name}"
    # `bench.py graphs` runs loat_graph.graph.bench.bench_graphs and records what it returns
    # (the real one builds all 120 scenes' graphs twice: too slow for a unit test)
    import loat_graph.graph.bench as graph_bench

    calls = []
    monkeypatch.setattr(
        graph_bench,
        "bench_graphs",
        lambda: calls.append(1) or {"n_scenes": 120, "position": {"build_s": 1.5}},
    )
    out = tmp_path / "graphs.json"
    figures = module.main(["graphs", "--json", str(out)])
    assert calls == [1]
    assert figures["bench"] == "graphs" and figures["position"] == {"build_s": 1.5}
    assert json.loads(out.read_text())["n_scenes"] == 120


def test_train_run_applies_the_algorithm_settings():
    """``bench.py train --ppo-epochs 2`` measures PPO with 2 epochs: the run's own config says so
    (a short real run in a fresh process, one worker)."""
    from loat_graph.bench.training import train_run

    r = train_run("ppo", 1, 2.0, n_envs=8, settings={"epochs": 2})
    assert r["algo"]["name"] == "ppo" and r["algo"]["epochs"] == 2
    assert r["decisions"] > 0 and r["decisions_per_s"] > 0


def test_train_bench_composes_the_loat_train_overrides():
    """``bench.py train --set algo.epochs=2 zones.n_zones=16 ...`` measures the run those
    ``loat-train`` overrides give (the study's zone settings), and its figures say so: PPO's
    epochs are the run's, not ``--ppo-epochs``' default (a short real run, one worker)."""
    from loat_graph.bench.training import bench_train

    out = bench_train(
        2.0, ("ppo",), workers=1, n_envs=8, overrides=("zones.n_zones=16", "algo.epochs=2")
    )
    assert out["ppo_epochs"] == 2 and out["zone_settings"]["n_zones"] == 16
    assert out["overrides"] == ["zones.n_zones=16", "algo.epochs=2"]
    assert out["decisions_ppo"] > 0 and out["decisions_per_s"] > 0
    assert tuple(out["phase_seconds_ppo"]) == PHASES  # where rank 0's time went, by phase


def test_learner_bench_times_the_phases_of_the_checkout_it_names(tmp_path):
    """``bench.py learner`` times rollouts and updates of one process in microseconds per
    decision, and ``--compare`` refuses a folder that is not a checkout (it would time the
    installed package instead). A short real run: N = 4, one timed rollout."""
    from loat_graph.bench.training import bench_learner

    out = bench_learner(("a2c",), n_envs=4, rollouts=1, rounds=1)
    for phase in ("env", "policy", "update"):
        assert out[f"us_per_decision_{phase}_a2c"] > 0
        assert len(out[f"us_per_decision_{phase}_a2c_runs"]) == 1
    with pytest.raises(ValueError, match="not a loat_graph checkout"):
        bench_learner(("a2c",), n_envs=4, rollouts=1, rounds=1, compare=str(tmp_path))


@pytest.mark.slow
def test_walk_table_bench_builds_then_reads_the_cache():
    """``bench.py walks --scenes 1``: the cold start builds a table per (room, target) it holds,
    the warm start reads them back from the cache folder in a fraction of the time (fresh
    processes, an empty cache folder of their own). ``near_best`` builds ``near``'s and
    ``pose_model_ties``' tables and holds its two legs besides."""
    from loat_graph.bench.training import bench_walk_tables

    out = bench_walk_tables("near_best", scenes=1)
    assert out["walk_goal"] == "near_best" and out["scenes"] == 2  # a train and a val room
    assert out["rows"] > 5 and out["goal_flat_mb"] > 0 and out["goal_move_mb"] > 0
    assert out["goal_legs_mb"] == pytest.approx(2 * out["goal_flat_mb"] + out["goal_move_mb"])
    assert 0 < out["warm_build_s"] < out["cold_build_s"] / 2
    assert out["cold_s_per_table"] > 0
