"""A2C and PPO on the batched zone environment: the batched evaluation equals the agent's, runs
end to end in one process and with two processes (torch.distributed), and bad settings fail
before any worker starts. (The low-level baselines' runs: tests/lowlevel/test_vec.py.)"""

from __future__ import annotations

import pytest
import torch

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A2CConfig, PPOConfig, RunConfig, algo_config
from loat_graph.a3c.sync import PHASES
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import ZoneTables, evaluate_vec
from loat_graph.sim.world import load_world


@pytest.mark.parametrize(
    ("affinity", "walk_goal"), [("none", "anchor"), ("loat", "anchor"), ("none", "pose_model")]
)
def test_batched_evaluation_equals_the_agent(affinity, walk_goal):
    episodes = load_episodes(suite_episode_file("small", "val"))[::25]
    torch.manual_seed(3)
    model = build_policy(PolicyConfig(affinity=affinity)).eval()
    graphs = SceneGraphs()
    worlds = [load_world(n) for n in sorted({e.scene for e in episodes})]
    tables = ZoneTables(worlds, graphs, walk_goal=walk_goal)
    batched = evaluate_vec(model, tables, episodes, n=16)
    agent = PolicyAgent(model, graphs)
    agent.walk_goal = walk_goal
    agent = run_episodes(agent, episodes, progress=False)
    assert [(r.id, r.success, r.steps) for r in batched] == [
        (r.id, r.success, r.steps) for r in agent
    ]
    assert len({r.steps for r in batched}) > 3  # not a degenerate policy


def _small(tmp_path, algo) -> RunConfig:
    return RunConfig(
        name="t",
        out_dir=str(tmp_path / "run"),
        suite="small",
        val_suites=("small",),
        val_episodes=16,
        eval_every=1024,
        checkpoint_every=1024,
        progress=False,
        algo=algo,
    )


@pytest.mark.slow
@pytest.mark.parametrize("cls", [A2CConfig, PPOConfig])
def test_single_process_run(tmp_path, cls):
    algo = cls(
        backend="single",
        workers=1,
        envs_per_worker=16,
        rollout=4,
        total_decisions=3000,
        **({"minibatches": 2} if cls is PPOConfig else {}),
    )
    s = trainer.train(_small(tmp_path, algo))
    assert s["decisions"] >= 3000 and len(s["history"]) >= 2
    # Where the loop's time went: every phase measured, none waiting with one process, and
    # together no more than the run's training time (validation is in it, not in a phase).
    phases = s["phase_seconds"]
    assert tuple(phases) == PHASES and phases["sync"] == 0.0
    assert min(phases["env"], phases["policy"], phases["update"]) > 0.0
    assert sum(phases.values()) <= s["train_seconds"]
    doc = read_checkpoint(tmp_path / "run" / "best.pt")
    assert doc["config"]["algo"]["name"] == algo.name
    first = read_checkpoint(tmp_path / "run" / "last.pt")["model"]
    fresh = build_policy(PolicyConfig()).state_dict()
    assert any(not torch.equal(first[k], fresh[k]) for k in fresh if k.startswith("actor"))


@pytest.mark.slow
def test_two_processes_keep_equal_weights(tmp_path):
    algo = A2CConfig(backend="local", workers=2, envs_per_worker=8, rollout=4, total_decisions=2000)
    s = trainer.train(_small(tmp_path, algo))
    assert s["decisions"] >= 2000
    assert s["decisions"] % (2 * 8 * 4) == 0  # both ranks' decisions are counted
    assert s["phase_seconds"]["sync"] > 0.0  # rank 0 waits in the gradient all-reduce


@pytest.mark.parametrize(
    "bad, key",
    [
        ({"name": "a2c", "clip": 0.1}, "algo.clip"),
        ({"name": "a2c", "envs_per_worker": 0}, "algo.envs_per_worker"),
        ({"name": "ppo", "envs_per_worker": 2000}, "algo.envs_per_worker"),
        ({"name": "a2c", "workers": 100}, "algo.workers"),
        ({"name": "a2c", "backend": "ray"}, "algo.backend"),
        ({"name": "ppo", "minibatches": 64, "envs_per_worker": 16}, "algo.minibatches"),
        ({"name": "sarsa"}, "algo.name"),
        ({"name": "ppo", "weight_decay": -0.1}, "algo.weight_decay"),
        ({"name": "a3c", "weight_decay": 0.1}, "algo.weight_decay"),
    ],
)
def test_bad_algo_settings_name_the_key(bad, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        algo_config(bad)


def test_a_minibatch_of_a_stacked_rollout_is_its_episodes_step_by_step():
    """The update stacks a rollout's T batches once and takes each minibatch's rows from it:
    the same rows, time-major, as stacking the minibatch's episodes of every step."""
    from dataclasses import dataclass

    from loat_graph.a3c.sync import minibatch
    from loat_graph.batching import batch_rows as rows
    from loat_graph.batching import stack_batches as stack

    @dataclass(frozen=True)
    class Batch:
        x: torch.Tensor
        y: torch.Tensor | None = None

    n_steps, n = 3, 5
    steps = [Batch(torch.arange(n) + 10 * t) for t in range(n_steps)]  # episode i at step t
    envs = torch.tensor([4, 1])
    got = minibatch(stack(steps), n_steps, n, envs)
    assert got.x.tolist() == [4, 1, 14, 11, 24, 21]
    assert got.y is None
    assert torch.equal(got.x, stack([rows(b, envs) for b in steps]).x)
    # A2C's one minibatch, every episode in order, is the stacked rollout itself (no copy);
    # every episode in another order is not.
    flat = stack(steps)
    assert minibatch(flat, n_steps, n, torch.arange(n)) is flat
    perm = torch.tensor([1, 0, 2, 3, 4])
    assert minibatch(flat, n_steps, n, perm).x.tolist()[:2] == [1, 0]
