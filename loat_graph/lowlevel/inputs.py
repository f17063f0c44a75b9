"""Turning ``GridNavEnv`` observations into the low-level policy's tensors, one episode at a time."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from loat_graph.lowlevel.model import NO_ACTION, LowLevelInput
from loat_graph.lowlevel.subgoal import ScenePlanner, SubgoalPlanners
from loat_graph.sim.env import GridNavEnv


class EpisodeInputs:
    """Inputs of one episode: remembers the previous action and, with ``planners``, recomputes
    HOZ's sub-goal at every step (batch of one).

    Args:
        env: the episode's environment (after ``reset``).
        planners: sub-goal planners (None: SAVN's inputs only).
    """

    def __init__(self, env: GridNavEnv, planners: SubgoalPlanners | None = None) -> None:
        self.env = env
        self.target = torch.tensor([env.target_idx])
        self.planner: ScenePlanner | None = None
        if planners is not None:
            self.planner = planners.get(env.world.scene.name)
            if self.planner.graph.vocab != env.world.vocab:
                raise ValueError(
                    f"EpisodeInputs: the zone graph of {env.world.scene.name} and its "
                    "world have different vocabularies; rebuild the graph cache"
                )
        self.prev_action = NO_ACTION

    def __call__(self, obs: dict[str, Any]) -> LowLevelInput:
        detected = torch.from_numpy(np.asarray(obs["detected"], dtype=np.float32))[None]  # (1, V)
        prev = torch.tensor([self.prev_action])
        if self.planner is None:
            return LowLevelInput(detected, self.target, prev)
        row, scalars = self.planner.inputs(int(obs["pose"]), int(obs["target"]))
        return LowLevelInput(
            detected,
            self.target,
            prev,
            torch.from_numpy(row)[None],
            torch.from_numpy(scalars)[None],
        )

    def record(self, action: int) -> None:
        self.prev_action = int(action)
