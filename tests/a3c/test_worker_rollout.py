"""A3C's zone rollout (``A3CWorker.rollout``) against an independent replay: the decisions the
policy chose, replayed on fresh zone environments of the same episodes, give the rewards and
episode ends the worker hands to the loss, in order; a finished episode is replaced at once and
its LSTM state reset; episodes carry on across rollouts; the gradients are finite and reach the
policy."""

from __future__ import annotations

import pytest
import torch

from loat_graph.a3c import worker as worker_module
from loat_graph.a3c.config import A3CConfig, RunConfig
from loat_graph.a3c.worker import A3CWorker
from loat_graph.episodes import EpisodeSampler
from loat_graph.metrics import spl
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.sim.env import STEP_PENALTY, SUCCESS_REWARD, GridNavEnv
from loat_graph.sim.world import load_world

N, ROLLOUT, ROLLOUTS = 3, 6, 3


@pytest.fixture(scope="module")
def recorded():
    """Run ROLLOUTS rollouts of a worker, recording what went in and out of every step."""
    cfg = RunConfig(
        seed=3,
        progress=False,
        algo=A3CConfig(backend="single", rollout=ROLLOUT, envs_per_worker=N, workers=1),
    )
    torch.manual_seed(0)
    model = build_policy(PolicyConfig(affinity="none"))
    worlds = [load_world("FloorPlan1"), load_world("FloorPlan201")]
    sampler = EpisodeSampler(worlds, ("Fridge", "Television", "Sofa", "Toaster", "Mug"), seed=5)
    w = A3CWorker(0, cfg, model, sampler, SceneGraphs())

    created: list[tuple] = []  # (world, target, start) of each episode, in creation order
    new_episode = w._new_episode

    def recording_new_episode():
        ep = new_episode()
        created.append((ep.env.world, ep.env.target, ep.env.start, ep))
        return ep

    w._new_episode = recording_new_episode
    steps: list[dict] = []  # one per decision step: the episodes, hidden in, actions
    act = model.act

    def recording_act(batch, hidden, *args, **kwargs):
        out = act(batch, hidden, *args, **kwargs)
        steps.append(
            {
                "episodes": list(w.episodes),
                "hidden": (hidden[0].detach().clone(), hidden[1].detach().clone()),
                "out_hidden": (out.hidden[0].detach().clone(), out.hidden[1].detach().clone()),
                "action": out.action.clone(),
            }
        )
        return out

    model.act = recording_act
    losses: list[dict] = []
    real_loss = worker_module.a3c_loss

    def recording_loss(log_probs, values, entropies, rewards, bootstrap, *args, **kwargs):
        losses.append({"rewards": rewards.clone(), "dones": kwargs["dones"].clone()})
        return real_loss(log_probs, values, entropies, rewards, bootstrap, *args, **kwargs)

    mp = pytest.MonkeyPatch()
    mp.setattr(worker_module, "a3c_loss", recording_loss)
    try:
        stats, grads = [], []
        for _ in range(ROLLOUTS):
            g, s = w.gradients()
            grads.append(g)
            stats.append(s)
    finally:
        mp.undo()
    return model, created, steps, losses, stats, grads


def test_rollout_matches_a_replay_of_its_decisions(recorded):
    model, created, steps, losses, stats, _ = recorded
    assert len(steps) == ROLLOUT * ROLLOUTS and len(losses) == ROLLOUTS
    rewards = torch.cat([x["rewards"] for x in losses])  # (T, N)
    dones = torch.cat([x["dones"] for x in losses])
    # Replay every episode on its own, with the zones the policy chose for it.
    replay: dict[int, tuple] = {}
    graphs = SceneGraphs()
    finished = []
    for t, step in enumerate(steps):
        for i, ep in enumerate(step["episodes"]):
            if id(ep) not in replay:
                world, target, start, _ = next(c for c in created if c[3] is ep)
                env = GridNavEnv(world, target, start)
                env.reset()
                graph, prior = graphs.get(world.scene.name)
                zenv = ZoneNavEnv(graph, prior)
                replay[id(ep)] = (env, zenv, zenv.reset(env))
            env, zenv, obs = replay[id(ep)]
            assert obs is not None  # the worker never steps a finished episode
            zone = int(step["action"][i])
            assert obs.valid[zone]  # the policy's mask is the environment's
            steps0 = env.steps
            obs, res = zenv.step(zone)
            replay[id(ep)] = (env, zenv, obs)
            assert rewards[t, i].item() == pytest.approx(res.reward)
            assert bool(dones[t, i]) == res.done
            # Semi-MDP rewards: one penalty per low-level action, the bonus on success.
            n = env.steps - steps0
            expected = (n - 1) * STEP_PENALTY + SUCCESS_REWARD if res.success else n * STEP_PENALTY
            assert res.reward == pytest.approx(expected)
            if res.done:
                finished.append(
                    (env.success, env.steps, spl(env.success, env.shortest_path, env.steps))
                )
    reported = [(e["success"], e["steps"], e["spl"]) for s in stats for e in s.episodes]
    assert reported == finished and len(finished) >= 2
    assert all(s.decisions == ROLLOUT * N for s in stats)


def test_finished_episodes_are_replaced_and_their_state_reset(recorded):
    _, _, steps, losses, _, _ = recorded
    dones = torch.cat([x["dones"] for x in losses])
    assert steps[0]["hidden"][0].abs().sum() == 0  # the first rollout starts from zero
    resets = 0
    for t in range(1, len(steps)):
        prev, now = steps[t - 1], steps[t]
        for i in range(N):
            h_in, c_in = now["hidden"][0][i], now["hidden"][1][i]
            if dones[t - 1, i]:
                assert now["episodes"][i] is not prev["episodes"][i]  # a new episode
                assert h_in.abs().sum() == 0 and c_in.abs().sum() == 0
                resets += 1
            else:  # the same episode carries on, across rollouts too, with its LSTM state
                assert now["episodes"][i] is prev["episodes"][i]
                assert torch.equal(h_in, prev["out_hidden"][0][i])
                assert torch.equal(c_in, prev["out_hidden"][1][i])
                assert h_in.abs().sum() > 0
    assert resets >= 2


def test_gradients_are_finite_and_reach_the_policy(recorded):
    model, _, _, _, stats, grads = recorded
    params = [p for p in model.parameters() if p.requires_grad]
    for g in grads:
        assert len(g) == len(params)
        got = [x for x in g if x is not None]
        assert got and all(torch.isfinite(x).all() for x in got)
        assert sum(float(x.abs().sum()) for x in got) > 0
    assert all(s.loss == s.loss for s in stats)  # not NaN
