"""Training end to end: real scenes, real torch multiprocessing, real Ray (small budgets)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A3CConfig, RunConfig
from loat_graph.a3c.method import load_agent
from loat_graph.a3c.worker import A3CWorker, NonFiniteLoss
from loat_graph.policy.checkpoint import read_checkpoint


def small(tmp_path, **algo) -> RunConfig:
    return RunConfig(
        name="t",
        out_dir=str(tmp_path / "run"),
        val_episodes=8,
        eval_every=10**9,
        checkpoint_every=10**9,
        progress=False,
        algo=A3CConfig(**{"backend": "single", "total_decisions": 60, **algo}),
    )


def cli(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "loat_graph.cli.train", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_single_process_run_is_repeatable(tmp_path):
    a = trainer.train(small(tmp_path / "a"))
    b = trainer.train(small(tmp_path / "b"))
    assert a["decisions"] == b["decisions"] >= 60
    wa = read_checkpoint(tmp_path / "a" / "run" / "last.pt")["model"]
    wb = read_checkpoint(tmp_path / "b" / "run" / "last.pt")["model"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    for name in ("best.pt", "last.pt", "scalars.csv", "summary.json"):
        assert (tmp_path / "a" / "run" / name).exists()
    # the machine that trained is recorded: weights match bit for bit only on like machines
    host = json.loads((tmp_path / "a" / "run" / "summary.json").read_text())["host"]
    assert host["torch_threads"] == torch.get_num_threads() >= 1
    assert host["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert host["cpu_model"] and host["torch"] == torch.__version__
    assert list((tmp_path / "a" / "run" / "tb").iterdir())


def test_nan_loss_stops_with_step_and_checkpoint(tmp_path, monkeypatch):
    def bad(self):
        raise NonFiniteLoss("worker 0: loss is nan")

    monkeypatch.setattr(A3CWorker, "rollout", bad)
    with pytest.raises(
        RuntimeError, match=r"loss is nan at decision 0; last good checkpoint: .*last\.pt"
    ):
        trainer.train(small(tmp_path))


def test_dead_worker_is_replaced(tmp_path, monkeypatch, capsys):
    real = trainer._worker_process

    def flaky(rank, s, shared, optimizer, out_q, stop, restarts):
        if rank == 1 and restarts == 0:
            os._exit(3)
        real(rank, s, shared, optimizer, out_q, stop, restarts)

    monkeypatch.setattr(trainer, "_worker_process", flaky)
    out = trainer.train(small(tmp_path, backend="local", workers=2, total_decisions=80))
    assert out["decisions"] >= 80
    assert "worker 1 died (exit code 3); starting a replacement (1/3)" in capsys.readouterr().out


def test_incompatible_checkpoint_is_refused(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"format": "loat_graph.checkpoint", "version": 99}, path)
    with pytest.raises(ValueError, match="version 99 is not supported"):
        read_checkpoint(path)
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable loat_graph checkpoint"):
        read_checkpoint(path)
    with pytest.raises(FileNotFoundError):
        load_agent(tmp_path / "missing.pt")


@pytest.mark.parametrize(
    "args,message",
    [
        (["experiment=nope"], "experiment"),
        (["experiment=hoz", "algo.backend=gpu"], "algo.backend='gpu'"),
        (["experiment=hoz", "model.affinity=foo"], "model.affinity='foo'"),
        (["experiment=hoz", "zones.map_prior=some"], "map_prior='some'"),
    ],
)
def test_bad_configs_fail_before_any_worker(args, message, tmp_path):
    p = cli(*args, f"out_dir={tmp_path}", timeout=120)
    assert p.returncode != 0
    assert message in p.stderr
    assert not (tmp_path / "last.pt").exists()


@pytest.mark.slow
def test_tiny_run_in_a_subprocess_then_evaluate(tmp_path):
    out = tmp_path / "tiny"
    p = cli("experiment=hoz_ga", "debug=tiny", f"out_dir={out}", "progress=false")
    assert p.returncode == 0, p.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["decisions"] >= 1500 and summary["best_val_spl"] > 0
    header = (out / "scalars.csv").read_text().splitlines()[0].split(",")
    assert {"loss", "entropy", "gamma", "train_sr", "val_spl"} <= set(header)
    agent = load_agent(out / "best.pt")
    assert agent.policy.affinity_mode == "ga"


@pytest.mark.slow
def test_a_val_set_without_long_trials_validates(tmp_path):
    """One val episode, a short one: the L >= 5 figures are None, and the run still finishes
    (it once failed formatting them after training)."""
    out = tmp_path / "v1"
    p = cli(
        "experiment=hoz", "debug=tiny", f"out_dir={out}", "val_suites=[hoz22]", "val_episodes=1"
    )
    assert p.returncode == 0, p.stderr[-2000:]
    (first, *_) = json.loads((out / "summary.json").read_text())["history"]
    assert first["val_spl_long"] is None and first["val_spl"] is not None


@pytest.mark.slow
def test_resume_after_kill_loses_at_most_one_checkpoint_interval(tmp_path):
    out = tmp_path / "r"
    args = [
        "experiment=hoz",
        f"out_dir={out}",
        "progress=false",
        "checkpoint_every=200",
        "eval_every=100000",
        "val_episodes=8",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "loat_graph.cli.train", *args, "algo.total_decisions=1000000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 300
        while not (out / "last.pt").exists() and time.time() < deadline:
            time.sleep(0.5)
        time.sleep(2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    saved = read_checkpoint(out / "last.pt")["counters"]["decisions"]
    assert saved >= 200
    p = cli(*args, "resume=true", f"algo.total_decisions={saved + 150}")
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"resumed from {out / 'last.pt'} at {saved} decisions" in p.stdout
    assert json.loads((out / "summary.json").read_text())["decisions"] >= saved + 150


@pytest.mark.slow
def test_ray_backend_trains_for_real(tmp_path):
    pytest.importorskip("ray")
    out = trainer.train(small(tmp_path, backend="ray", workers=2, total_decisions=40))
    assert out["decisions"] >= 40
    assert read_checkpoint(tmp_path / "run" / "last.pt")["counters"]["updates"] > 0
