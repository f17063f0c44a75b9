"""Detectors where they are chosen: ``loat-eval detector=...`` for every agent (output with
``false_done_rate``), re-perception from the command line, and ``loat-train detector=...``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A2CConfig, A3CConfig, RunConfig
from loat_graph.cli.evaluate import run
from loat_graph.metrics import EpisodeResult, false_done_rate, summarize
from loat_graph.paths import conf_dir
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.runtime.checkpoints import untrained_checkpoint
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.visibility import DetectorConfig

AGENTS = sorted(p.stem for p in (conf_dir() / "agent").glob("*.yaml"))


def eval_cfg(*overrides: str):
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        return compose("eval", overrides=["n_boot=0", "progress=false", "limit=2", *overrides])


def test_presets_compose_to_detector_configs():
    for name in ("exact", "realistic", "harsh"):
        det = instantiate(eval_cfg(f"detector={name}").detector)
        assert isinstance(det, DetectorConfig) and det.noisy == (name != "exact")
    assert instantiate(eval_cfg("detector=exact").detector) == DetectorConfig()
    assert instantiate(eval_cfg("detector=realistic").detector).noise == NoiseModel()
    harsh = instantiate(eval_cfg("detector=harsh").detector).noise
    assert harsh.recall < NoiseModel().recall and harsh.clutter_rate > NoiseModel().clutter_rate


@pytest.mark.slow
@pytest.mark.parametrize("agent", AGENTS)
def test_every_agent_runs_with_the_realistic_detector(agent, tmp_path):
    out = run(
        eval_cfg(
            f"agent={agent}", "detector=realistic", "suite=small", f"output={tmp_path / 'r.json'}"
        )
    )
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["false_done_rate"] == out["false_done_rate"]
    flags = [e["false_done"] for e in doc["episodes"]]
    assert doc["false_done_rate"] == sum(flags) / len(flags)
    assert all(not (e["false_done"] and e["success"]) for e in doc["episodes"])


@pytest.mark.slow
def test_checkpoints_run_with_the_realistic_detector_and_reperception(tmp_path):
    ck = untrained_checkpoint(tmp_path / "u.pt")
    out = run(
        eval_cfg(
            f"checkpoint={ck}",
            "detector=realistic",
            "reperception.confirm_views=2",
            "reperception.forget_after=2",
        )
    )
    assert out["n"] == 2 and 0.0 <= out["false_done_rate"] <= 1.0
    # The setting reaches the agent: confirming a found target costs steps.
    plain = run(eval_cfg("agent=nearest_unvisited", "detector=realistic", "limit=4"))
    confirmed = run(
        eval_cfg(
            "agent=nearest_unvisited",
            "detector=realistic",
            "limit=4",
            "reperception.confirm_views=2",
        )
    )
    steps = lambda o: sum(e["steps"] for e in o["episodes"] if e["success"])  # noqa: E731
    assert plain["sr"] > 0 and steps(confirmed) > steps(plain)
    with pytest.raises(ValueError, match="reperception: zone agents only"):
        run(eval_cfg("agent=random", "reperception.confirm_views=2"))
    with pytest.raises(ValueError, match="reperception.views"):
        run(eval_cfg("agent=nearest_unvisited", "+reperception.views=2"))


@pytest.mark.slow
def test_loat_eval_cli_writes_false_done_rate(tmp_path):
    out = tmp_path / "e.json"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "loat_graph.cli.evaluate",
            "agent=random",
            "detector=realistic",
            "limit=3",
            "n_boot=0",
            "progress=false",
            f"output={out}",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    doc = json.loads(out.read_text())
    assert doc["false_done_rate"] == 1.0  # a random Done is (almost always) a false one
    assert doc["config"]["detector"]["noise"]["_target_"].endswith("NoiseModel")


def test_false_done_rate_counts_failed_dones():
    ep = lambda i, success, false_done: EpisodeResult(  # noqa: E731
        f"e{i}", "FloorPlan1", "kitchen", "Mug", True, 5, success, 10, false_done
    )
    rs = [ep(0, True, False), ep(1, False, True), ep(2, False, False), ep(3, False, True)]
    assert false_done_rate(rs) == 0.5 and false_done_rate([]) is None
    s = summarize(rs, n_boot=0)
    assert s["false_done_rate"] == 0.5 and s["per_room"]["kitchen"]["false_done_rate"] == 0.5


def _small(tmp_path, algo=None, detector=None) -> RunConfig:
    return RunConfig(
        name="t",
        out_dir=str(tmp_path / "run"),
        val_episodes=8,
        eval_every=10**9,
        checkpoint_every=10**9,
        progress=False,
        algo=algo or A3CConfig(backend="single", total_decisions=60),
        detector=detector or DetectorConfig(),
    )


def test_batched_trainer_takes_the_noise_model_and_refuses_legacy_noise(tmp_path):
    noisy = DetectorConfig(noise=NoiseModel())
    s = trainer.setup(_small(tmp_path, A2CConfig(backend="single"), noisy))
    assert s.method.tables.detections is not None  # training and val scenes meet the noise
    assert all(w.detector == noisy for w in s.method.tables.worlds)
    with pytest.raises(ValueError, match="legacy per-call noise"):
        trainer.setup(_small(tmp_path, A2CConfig(backend="single"), DetectorConfig(miss_prob=0.1)))
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "loat_graph.cli.train",
            "experiment=hoz",
            "algo=a2c",
            "detector=exact",
            "detector.miss_prob=0.1",
            f"out_dir={tmp_path / 'x'}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 2
    assert (
        p.stderr.strip()
        .splitlines()[-1]
        .startswith(
            "loat-train: detector.miss_prob / detector.false_positive_prob (legacy per-call noise) "
            "need algo=a3c"
        )
    )


@pytest.mark.slow
def test_a3c_trains_on_noisy_episodes(tmp_path):
    noisy = DetectorConfig(noise=NoiseModel(clutter_rate=0.05))
    assert all(
        w.detector.noise is not None for w in trainer.setup(_small(tmp_path, None, noisy)).worlds
    )
    trainer.train(_small(tmp_path / "exact"))
    trainer.train(_small(tmp_path / "noisy", None, noisy))
    a = read_checkpoint(tmp_path / "exact" / "run" / "last.pt")["model"]
    b = read_checkpoint(tmp_path / "noisy" / "run" / "last.pt")["model"]
    assert not all(torch.equal(a[k], b[k]) for k in a)  # the noise reached the episodes
