"""The worker's rollouts and the evaluation agent on a real scene: LSTM state and previous
action reset at every episode, carried across the rollouts of one episode."""

import torch

from loat_graph.a3c.config import A3CConfig, LowLevelConfig, RunConfig
from loat_graph.episodes import EpisodeSampler
from loat_graph.lowlevel.method import LowLevelMethod
from loat_graph.lowlevel.model import NO_ACTION
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.world import load_world

METHOD = "loat_graph.lowlevel.method.LowLevelMethod"


def setup(subgoal: bool, rollout: int = 5):
    cfg = RunConfig(
        method=METHOD,
        lowlevel=LowLevelConfig(subgoal=subgoal, hidden=16),
        algo=A3CConfig(rollout=rollout, backend="single"),
    )
    method = LowLevelMethod(cfg)
    world = load_world("FloorPlan1")
    method.prepare([world], [])
    model = method.build_model()
    return method, model, world


def record_calls(model):
    calls = []
    act = model.act

    def spy(x, hidden, *args, **kwargs):
        calls.append((hidden[0].clone(), int(x.prev_action[0])))
        return act(x, hidden, *args, **kwargs)

    model.act = spy
    return calls


def set_done_bias(model, bias: float) -> None:
    with torch.no_grad():
        model.heads.bias[Action.DONE] = bias


def test_worker_resets_lstm_at_each_episode():
    method, model, world = setup(subgoal=True)
    set_done_bias(model, 30.0)  # every episode is one Done
    worker = method.make_worker(0, model, EpisodeSampler([world], ["Toaster"], seed=0))
    calls = record_calls(model)
    for _ in range(3):
        grads, stats = worker.gradients()
        assert stats.decisions == 1 and len(stats.episodes) == 1
        assert stats.episodes[0]["steps"] == 1
        assert len(grads) == len([p for p in model.parameters() if p.requires_grad])
    assert len(calls) == 3
    for h, prev in calls:
        assert not h.any() and prev == NO_ACTION


def test_worker_carries_lstm_across_rollouts_of_one_episode():
    method, model, world = setup(subgoal=False, rollout=4)
    set_done_bias(model, -30.0)  # never Done
    worker = method.make_worker(0, model, EpisodeSampler([world], ["Toaster"], seed=0))
    calls = record_calls(model)
    worker.gradients()
    last_hidden = worker.hidden[0].clone()
    _, stats = worker.gradients()
    assert stats.decisions == 4 and not stats.episodes
    assert torch.equal(calls[4][0], last_hidden) and last_hidden.any()
    assert calls[4][1] != NO_ACTION  # the previous action carries over too
    assert [prev for _, prev in calls[1:4]] != [NO_ACTION] * 3


def test_agent_resets_lstm_and_counts_every_action():
    method, model, world = setup(subgoal=True)
    set_done_bias(model, -30.0)
    agent = method.make_agent(model)
    calls = record_calls(agent.policy)
    starts = []
    for seed in (1, 2):
        env = GridNavEnv(world, "Toaster", seed=seed)
        env.reset()
        starts.append(len(calls))
        agent.run_episode(env, seed)
        assert env.done and not env.success and env.steps == env.max_steps
        assert len(calls) - starts[-1] == env.max_steps  # one policy call per low-level action
    for i in starts:
        assert not calls[i][0].any() and calls[i][1] == NO_ACTION
    assert calls[starts[1] - 1][0].any()
