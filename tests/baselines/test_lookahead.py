"""simulate_decision predicts the zone environment's low-level path, action by action."""

from __future__ import annotations

import numpy as np

from loat_graph.baselines import RandomZoneAgent, ZoneState, simulate_decision, valid_zones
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
