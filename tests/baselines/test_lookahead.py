"""simulate_decision predicts the zone environment's low-level path, action by action."""

from __future__ import annotations

import numpy as np

from loat_graph.baselines import RandomZoneAgent, ZoneState, simulate_decision, valid_zones
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.sim.detector_confirm import Reperception
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.world import load_world
from tests.baselines.conftest import zone_env


def test_prediction_matches_the_environment(small_test_episodes):
    agent = RandomZoneAgent()
    checked = 0
    for ep in small_test_episodes[::125][:8]:
        env, zenv, obs = zone_env(agent, ep.scene, ep.target, ep.start, seed=1)
        while obs is not None:
            state = ZoneState.of(zenv)
            assert np.array_equal(valid_zones(zenv, state), obs.valid)
            zone = agent.choose(obs, zenv)
            pred = simulate_decision(zenv, state, zone, env.goal)
            pose0 = env.pose_id
            obs, res = zenv.step(zone)
            assert pred.state.pose == env.pose_id
            if pred.sees is not None:
                assert env.success and res.steps == pred.sees + 1
            else:
                assert not env.success and res.steps == len(pred.poses)
                assert np.array_equal(pred.state.visited_cells, zenv.visited_cells) or env.done
            assert pred.truncated == (env.done and not env.success)
            assert pose0 == state.pose
            checked += 1
    assert checked > 8


def test_prediction_is_the_traced_path(small_test_episodes):
    """ZoneAgent.run_episode traces each decision's low-level poses; the prediction agrees."""
    agent = RandomZoneAgent()
    ep = small_test_episodes[300]
    env, zenv, obs = zone_env(agent, ep.scene, ep.target, ep.start, seed=2)
    env.reset()
    agent.run_episode(env, 2)
    assert agent.trace and sum(t["steps"] for t in agent.trace) == env.steps
    for t in agent.trace:
        assert len(t["path"]) == len(t["actions"]) + 1 == t["steps"] + 1
    assert agent.trace[0]["path"][0] == env.world.graph.pose_id(ep.start)
    assert agent.trace[-1]["path"][-1] == env.pose_id


def test_prediction_leaves_the_episode_alone(small_test_episodes):
    """Predicting steps nothing of the episode: pose, steps, visited zones and cells, and
    re-perception's views (a rehearsal walks with plain controllers)."""
    agent = RandomZoneAgent()
    ep = small_test_episodes[40]
    env = GridNavEnv(load_world(ep.scene), ep.target, ep.start, seed=4)
    env.reset()
    graph, prior = agent.graphs.get(ep.scene)
    zenv = ZoneNavEnv(graph, prior, reperception=Reperception(confirm_views=2))
    obs = zenv.reset(env)
    agent.begin(zenv, 4)
    checked = 0
    while obs is not None:
        state = ZoneState.of(zenv)
        views = list(zenv.confirm.recent)
        for zone in np.flatnonzero(obs.valid):
            simulate_decision(zenv, state, int(zone), env.goal)
        assert (env.pose_id, env.steps) == (state.pose, state.steps)
        assert np.array_equal(zenv.visited, state.visited)
        assert np.array_equal(zenv.visited_cells, state.visited_cells)
        assert zenv.confirm.recent == views
        obs, _ = zenv.step(agent.choose(obs, zenv))
        checked += 1
    assert checked > 2


def test_prediction_with_look_around(small_test_episodes):
    agent = RandomZoneAgent(look_around=True)
    checked = 0
    for ep in small_test_episodes[60::250]:
        env, zenv, obs = zone_env(agent, ep.scene, ep.target, ep.start, seed=5)
        assert zenv.controller.look_around
        while obs is not None:
            state = ZoneState.of(zenv)
            zone = agent.choose(obs, zenv)
            pred = simulate_decision(zenv, state, zone, env.goal)
            obs, res = zenv.step(zone)
            assert pred.state.pose == env.pose_id
            assert res.steps == (pred.sees + 1 if pred.sees is not None else len(pred.poses))
            checked += 1
    assert checked > 8
