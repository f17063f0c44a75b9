"""Resume and the run folder's files (issue 11): stale temporary files removed on start,
``config.json`` written only once a run started cleanly, ``scalars.csv`` cut back to the
checkpoint so decisions never go backwards, and a killed A2C run resumed from ``last.pt``."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A3CConfig, RunConfig
from loat_graph.a3c.logger import RunLogger, truncate_scalars
from loat_graph.policy.build import PolicyConfig
from loat_graph.policy.checkpoint import read_checkpoint


def small(out, **kw) -> RunConfig:
    algo = {"backend": "single", "total_decisions": 60, **kw.pop("algo", {})}
    return RunConfig(
        **{
            "name": "t",
            "out_dir": str(out),
            "val_episodes": 8,
            "eval_every": 10**9,
            "checkpoint_every": 10**9,
            "progress": False,
            "algo": A3CConfig(**algo),
            **kw,
        }
    )


def decisions(path) -> list[int]:
    with open(path, newline="") as f:
        return [int(r["decisions"]) for r in csv.DictReader(f)]


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_truncate_scalars_keeps_rows_up_to_the_checkpoint(tmp_path):
    path = tmp_path / "scalars.csv"
    header = ",".join(RunLogger.FIELDS)
    row = lambda d: f"{d},1,1,1.0,1.0" + "," * (len(RunLogger.FIELDS) - 5)  # noqa: E731
    path.write_text(
        "\r\n".join([header, row(100), row(200), row(300), "garbage", row(400)]) + "\r\n" + "50,1,"
    )  # the kill cut the last row
    assert truncate_scalars(path, 200) == 4
    assert decisions(path) == [100, 200]
    assert truncate_scalars(path, 200) == 0  # nothing more to drop: the file is left as it is
    logger = RunLogger(tmp_path, tensorboard=False, start_decisions=100)
    logger.log({"decisions": 150})
    logger.close()
    assert decisions(path) == [100, 150]
    assert path.read_text().splitlines()[0] == header
    assert truncate_scalars(tmp_path / "missing.csv", 0) == 0


def test_failed_setup_or_resume_leaves_config_json(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(FileNotFoundError):
        trainer.train(small(out, suite="nope"))
    assert not (out / "config.json").exists()

    out.mkdir()
    stale = out / f".last.pt.{dead_pid()}.abc123.tmp"  # left by a writer killed mid-write
    stale.write_bytes(b"half a checkpoint")
    trainer.train(small(out))
    assert not stale.exists()
    written = (out / "config.json").read_bytes()
    assert json.loads(written)["policy"]["hidden"] == 64
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")] == []

    other = small(out, resume=True, policy=PolicyConfig(hidden=32), algo={"total_decisions": 120})
    with pytest.raises(ValueError, match="checkpoint architecture"):
        trainer.train(other)
    assert (out / "config.json").read_bytes() == written  # the failed resume did not touch it


def test_resume_cuts_the_log_back_to_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    trainer.train(small(out))
    saved = read_checkpoint(out / "last.pt")["counters"]["decisions"]
    before = decisions(out / "scalars.csv")
    assert before and max(before) <= saved
    # Rows a killed run logged after its last checkpoint, the last one cut short.
    with open(out / "scalars.csv", "a", newline="") as f:
        f.write(f"{saved + 1000},9,9,9.0\r\n{saved + 2000},9,9,9.0\r\n{saved + 30}")
    out_summary = trainer.train(small(out, resume=True, algo={"total_decisions": saved + 60}))
    assert f"resumed from {out / 'last.pt'} at {saved} decisions" in capsys.readouterr().out
    after = decisions(out / "scalars.csv")
    assert after[: len(before)] == before
    assert after == sorted(after) and max(after) <= out_summary["decisions"]
    assert min(after[len(before) :]) > saved
    assert out_summary["decisions"] >= saved + 60


@pytest.mark.slow
def test_killed_a2c_run_resumes_from_last_checkpoint(tmp_path):
    out = tmp_path / "a2c"
    every, per_update = 2000, 16 * 8  # envs_per_worker x rollout decisions per update
    args = [
        "experiment=hoz",
        "algo=a2c",
        "suite=small",
        "val_suites=[small]",
        "val_episodes=8",
        "algo.envs_per_worker=16",
        "algo.workers=1",
        "algo.backend=single",
        f"checkpoint_every={every}",
        "eval_every=100000",
        "progress=false",
        f"out_dir={out}",
    ]
    cmd = [sys.executable, "-m", "loat_graph.cli.train", *args]
    proc = subprocess.Popen(
        [*cmd, "algo.total_decisions=100000000"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:  # kill it once it logged rows after a checkpoint
        deadline = time.time() + 400
        while time.time() < deadline:
            if (out / "last.pt").exists() and (out / "scalars.csv").exists():
                saved = read_checkpoint(out / "last.pt")["counters"]["decisions"]
                if max(decisions(out / "scalars.csv"), default=0) > saved:
                    break
            time.sleep(0.5)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    ckpt = read_checkpoint(out / "last.pt")["counters"]
    logged = max(decisions(out / "scalars.csv"))
    assert ckpt["decisions"] >= every and logged > ckpt["decisions"]
    assert logged - ckpt["decisions"] <= every + per_update  # at most one interval lost

    p = subprocess.run(
        [*cmd, "resume=true", f"algo.total_decisions={ckpt['decisions'] + 500}"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"resumed from {out / 'last.pt'} at {ckpt['decisions']} decisions" in p.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["decisions"] >= ckpt["decisions"] + 500
    assert summary["episodes"] > ckpt["episodes"] and summary["updates"] > ckpt["updates"]
    after = decisions(out / "scalars.csv")
    assert after == sorted(after)  # the killed run's rows after last.pt were dropped
    assert (
        json.loads((out / "config.json").read_text())["algo"]["total_decisions"]
        == ckpt["decisions"] + 500
    )
