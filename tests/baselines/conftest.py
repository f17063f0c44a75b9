"""Episodes on real iTHOR scenes for the zone-level baselines."""

from __future__ import annotations

import pytest

from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.scenes import Pose
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.world import load_world


@pytest.fixture(scope="session")
def small_test_episodes():
    return load_episodes(suite_episode_file("small", "test"))


def zone_env(agent, scene: str, target: str, start: Pose | None = None, seed: int = 0):
    """A reset (GridNavEnv, ZoneNavEnv, first ZoneObs) on a real scene, with ``agent``'s graphs."""
    env = GridNavEnv(load_world(scene), target, start, seed=seed)
    env.reset()
    graph, prior = agent.graphs.get(scene)
    zenv = ZoneNavEnv(graph, prior, look_around=agent.look_around)
    obs = zenv.reset(env)
    agent.begin(zenv, seed)
    return env, zenv, obs
