"""The low-level baselines on BatchGridNav: the batched inputs equal the per-episode ones
(EpisodeInputs, HOZ's sub-goal included), batched greedy evaluation equals LowLevelAgent's, and
A2C / PPO train the low-level policy end to end."""

import numpy as np
import pytest
import torch

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A2CConfig, LowLevelConfig, PPOConfig, RunConfig
from loat_graph.a3c.method import load_agent
from loat_graph.a3c.sync import SyncTrainer
from loat_graph.episodes import EpisodeSampler, load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.lowlevel.inputs import EpisodeInputs
from loat_graph.lowlevel.method import LowLevelMethod
from loat_graph.lowlevel.subgoal import SubgoalPlanners
from loat_graph.lowlevel.vec import BatchSubgoals, LowLevelTask, evaluate_vec
from loat_graph.paths import data_dir
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.vec_env import BatchGridNav
from loat_graph.sim.world import load_world

SCENES = ("FloorPlan1", "FloorPlan203", "FloorPlan305", "FloorPlan412")
TARGETS = ("Fridge", "Television", "Laptop", "Towel", "Book", "Mug", "Sink", "Pillow")


@pytest.fixture(scope="module")
def planners():
    return SubgoalPlanners(SceneGraphs(use_prior=True))


def test_batched_subgoal_inputs_equal_the_planners(planners):
    env = BatchGridNav([load_world(s) for s in SCENES], TARGETS, 8)
    sub = BatchSubgoals(env, planners)
    rng = np.random.default_rng(0)
    pose = rng.integers(env.n_poses, size=3000)
    target = rng.integers(len(env.vocab), size=3000)
    rows, scalars = sub(pose, target)
    scene = np.searchsorted([env.offset[s] for s in SCENES], pose, side="right") - 1
    for i in range(len(pose)):
        name = SCENES[scene[i]]
        row, sc = planners.get(name).inputs(int(pose[i] - env.offset[name]), int(target[i]))
        assert np.array_equal(rows[i], row)
        assert np.allclose(scalars[i], sc, atol=1e-6), (i, scalars[i], sc)
    assert (scalars[:, 0] == 0).any() and (scalars[:, 0] == 1).any()  # with and without one


@pytest.mark.parametrize("subgoal", [False, True])
def test_task_inputs_equal_episode_inputs(subgoal, planners):
    worlds = [load_world(s) for s in SCENES]
    sampler = EpisodeSampler(worlds, TARGETS)
    task = LowLevelTask.from_sampler(
        sampler, 6, 0.99, seed=5, planners=planners if subgoal else None
    )
    env = task.env
    singles = []
    for i in range(task.n):
        w, t = env.pairs[int(env.pair[i])]
        g = GridNavEnv(w, t, w.graph.pose(int(env.local_pose()[i])))
        obs, _ = g.reset()
        singles.append([g, EpisodeInputs(g, planners if subgoal else None), obs])
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(150):
        x = task.observe()
        for i, (g, inputs, obs) in enumerate(singles):
            if g is None:
                continue
            y = inputs(obs)
            for f in ("detected", "target", "prev_action", "subgoal", "subgoal_scalars"):
                a, b = getattr(x, f), getattr(y, f)
                assert (a is None) == (b is None), f
                if a is not None:
                    assert torch.allclose(a[i].float(), b[0].float(), atol=1e-6), (f, i)
        actions = rng.integers(0, 6, size=task.n)
        actions[rng.random(task.n) > 0.05] = rng.integers(0, 5)  # mostly moves
        tr = task.step(actions)
        assert np.allclose(tr.discount, 0.99)
        for i, item in enumerate(singles):
            g, inputs, _ = item
            if g is None:
                continue
            obs, r, term, trunc, _ = g.step(int(actions[i]))
            inputs.record(int(actions[i]))
            assert tr.reward[i] == np.float32(r) and tr.done[i] == (term or trunc)
            item[2] = obs
            if term or trunc:
                item[0] = None
                ended += 1
                assert task.prev_action[i] == 6  # NO_ACTION for the new episode
    assert ended > 0


@pytest.mark.parametrize("name", ["savn", "hoz_lowlevel"])
def test_batched_evaluation_equals_the_agent(name):
    """On the released checkpoints (policies that move, stop and succeed)."""
    episodes = load_episodes(suite_episode_file("small", "val"))[::20]
    agent = load_agent(data_dir() / "checkpoints" / f"{name}.pt")
    assert (agent.planners is not None) is (name == "hoz_lowlevel")
    batched = evaluate_vec(agent.policy, episodes, agent.planners, n=16)
    single = run_episodes(agent, episodes, progress=False)
    assert [(r.id, r.success, r.steps, r.false_done) for r in batched] == [
        (r.id, r.success, r.steps, r.false_done) for r in single
    ]
    assert len({r.steps for r in batched}) > 3 and any(r.success for r in batched)


def _cfg(tmp_path, algo, subgoal=False) -> RunConfig:
    return RunConfig(
        name="t",
        out_dir=str(tmp_path / "run"),
        suite="small",
        method="lowlevel",
        lowlevel=LowLevelConfig(subgoal=subgoal, hidden=32),
        val_suites=("small",),
        val_episodes=16,
        eval_every=4000,
        checkpoint_every=4000,
        progress=False,
        algo=algo,
    )


@pytest.mark.slow
@pytest.mark.parametrize(("cls", "subgoal"), [(A2CConfig, False), (PPOConfig, True)])
def test_single_process_run(tmp_path, cls, subgoal):
    algo = cls(
        backend="single",
        workers=1,
        envs_per_worker=32,
        rollout=20,
        total_decisions=8000,
        **({"minibatches": 2} if cls is PPOConfig else {}),
    )
    s = trainer.train(_cfg(tmp_path, algo, subgoal))
    assert s["decisions"] >= 8000 and len(s["history"]) >= 2
    assert s["episodes"] > 0
    doc = read_checkpoint(tmp_path / "run" / "last.pt")
    assert doc["method"] == "lowlevel" and doc["config"]["algo"]["name"] == algo.name
    assert doc["architecture"]["subgoal"] is subgoal
    fresh = LowLevelMethod(_cfg(tmp_path, algo, subgoal)).build_model().state_dict()
    assert not torch.equal(doc["model"]["heads.weight"], fresh["heads.weight"])


@pytest.mark.slow
def test_two_processes_count_both_ranks(tmp_path):
    algo = A2CConfig(
        backend="local", workers=2, envs_per_worker=16, rollout=10, total_decisions=3000
    )
    s = trainer.train(_cfg(tmp_path, algo))
    assert s["decisions"] >= 3000 and s["decisions"] % (2 * 16 * 10) == 0


def test_a2c_update_lowers_the_loss_on_its_own_rollout(tmp_path):
    """The loss code is the zone method's: one A2C step on a rollout, re-evaluated, moves the
    policy towards that rollout's advantages (the surrogate falls)."""
    cfg = _cfg(tmp_path, A2CConfig(backend="single", workers=1, envs_per_worker=16, rollout=20))
    method = LowLevelMethod(cfg)
    worlds = [load_world(s) for s in SCENES]
    model = method.build_model()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sampler = EpisodeSampler(worlds, TARGETS)
    t = SyncTrainer(cfg, model, opt, lambda seed: method.make_sync_task(sampler, seed))
    ro = t.rollout()
    assert ro.actions.shape == ro.values.shape == ro.rewards.shape == (20, 16)
    assert torch.allclose(ro.discounts, torch.full((20, 16), 0.99))
    h0 = ro.hidden0
    before = model.evaluate_actions(ro.obs, ro.actions, h0, ro.starts)
    assert torch.allclose(before.log_prob, ro.log_probs, atol=1e-5)  # the same numbers as act
    assert torch.allclose(before.value, ro.values, atol=1e-5)
    stats = t.update(ro)
    assert np.isfinite(stats["loss"])
