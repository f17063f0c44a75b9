"""End to end: ``loat-train experiment=hoz_lowlevel debug=tiny`` in a subprocess (the
experiment's PPO over BatchGridNav, and SAVN's A3C), then its checkpoint through
``load_agent`` on test episodes (as ``loat-eval checkpoint=...`` does)."""

import json
import subprocess
import sys

import pytest

from loat_graph.a3c.method import load_agent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.lowlevel.agent import LowLevelAgent
from loat_graph.policy.checkpoint import read_checkpoint


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "a3c"])
def test_tiny_train_then_evaluate_checkpoint(tmp_path, algo):
    out = tmp_path / "run"
    extra = ["algo.envs_per_worker=8"] if algo == "ppo" else ["algo=a3c"]
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "loat_graph.cli.train",
            "experiment=hoz_lowlevel",
            "debug=tiny",
            "algo.total_decisions=400",
            "eval_every=300",
            "val_episodes=8",
            "progress=false",
            f"out_dir={out}",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["decisions"] >= 400 and summary["history"]
    doc = read_checkpoint(out / "best.pt")
    assert doc["method"] == "lowlevel" and doc["config"]["algo"]["name"] == algo
    assert doc["architecture"] == {"hidden": 128, "subgoal": True, "embed": 192}
    agent = load_agent(out / "best.pt")
    assert isinstance(agent, LowLevelAgent) and agent.planners is not None
    episodes = load_episodes(suite_episode_file("hoz22", "test"))[::200]
    results = run_episodes(agent, episodes, progress=False)
    assert len(results) == len(episodes)
    assert all(1 <= r.steps <= 200 for r in results)
    again = run_episodes(load_agent(out / "best.pt"), episodes, progress=False)
    assert [r.steps for r in again] == [r.steps for r in results]  # greedy: reproducible
