"""Agents that ``loat-eval`` runs: the protocol and the training-free low-level baselines.

Every agent drives a ``GridNavEnv`` to the end of an episode, so low-level agents and zone-level
agents (which walk with the grid controller) are scored on the same low-level actions.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol

import numpy as np

from loat_graph.sim.controller import greedy_action
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import N_ACTIONS, Action


class Agent(Protocol):
    """Runs one whole episode on ``env`` (until Done or the step limit)."""

    def run_episode(self, env: GridNavEnv, seed: int) -> None: ...


class StepAgent(ABC):
    """An agent that picks one low-level action per observation."""

    def reset(self, env: GridNavEnv, seed: int) -> None:  # noqa: B027 - an optional hook
        """Called at the start of each episode (default: nothing to reset)."""

    @abstractmethod
    def act(self, obs: dict[str, Any], env: GridNavEnv) -> int:
        """The next action (``loat_graph.sim.grid.Action``)."""

    def run_episode(self, env: GridNavEnv, seed: int) -> None:
        obs = env._obs()
        self.reset(env, seed)
        while not env.done:
            obs, *_ = env.step(self.act(obs, env))


class RandomAgent(StepAgent):
    """Uniform over the six actions, Done included (with SAVN's strict Done, a random Done ends
    the episode, which is why its SR is near zero)."""

    def reset(self, env: GridNavEnv, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs: dict[str, Any], env: GridNavEnv) -> int:
        return int(self.rng.integers(N_ACTIONS))


class OracleAgent(StepAgent):
    """Follows a shortest path to the nearest pose seeing the target and issues Done there.
    Scores SR 1 and SPL 1 by construction: a check of the whole chain."""

    def reset(self, env: GridNavEnv, seed: int) -> None:
        self.dist = env.world.distances(env.target)

    def act(self, obs: dict[str, Any], env: GridNavEnv) -> int:
        if self.dist[env.pose_id] == 1:
            return int(Action.DONE)
        return greedy_action(env.next_pose, self.dist, env.pose_id)
