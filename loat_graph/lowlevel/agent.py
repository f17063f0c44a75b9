"""The evaluation agent of the low-level baselines: one policy action per ``GridNavEnv`` step."""

from __future__ import annotations

from typing import Any

import torch

from loat_graph.eval.agents import StepAgent
from loat_graph.lowlevel.inputs import EpisodeInputs
from loat_graph.lowlevel.model import LowLevelPolicy
from loat_graph.lowlevel.subgoal import SubgoalPlanners
from loat_graph.sim.env import GridNavEnv


class LowLevelAgent(StepAgent):
    """A trained ``LowLevelPolicy``: greedy (argmax) by default, as SAVN's and HOZ's evaluation;
    sampled with a per-episode generator otherwise. The LSTM state starts at zero every episode.

    Args:
        policy: the trained policy (put in eval mode; pass a copy if it keeps training).
        planners: HOZ's sub-goal planners (required when ``policy.subgoal``).
        deterministic: argmax instead of sampling. (default True)
    """

    def __init__(
        self,
        policy: LowLevelPolicy,
        planners: SubgoalPlanners | None = None,
        deterministic: bool = True,
    ) -> None:
        if policy.subgoal and planners is None:
            raise ValueError("LowLevelAgent: the policy takes sub-goal inputs; pass planners")
        self.policy = policy.eval()
        self.planners = planners if policy.subgoal else None
        self.deterministic = deterministic

    def reset(self, env: GridNavEnv, seed: int) -> None:
        if len(env.world.vocab) != self.policy.vocab_size:
            raise ValueError(
                f"LowLevelAgent: {env.world.scene.name} has {len(env.world.vocab)} "
                f"categories, the policy {self.policy.vocab_size}"
            )
        self.inputs = EpisodeInputs(env, self.planners)
        self.hidden = self.policy.initial_hidden(1)
        self.generator = torch.Generator().manual_seed(seed)

    def run_episode(self, env: GridNavEnv, seed: int) -> None:
        # Batch-1 steps gain nothing from intra-op threads, and while A3C workers hold the
        # cores (validation runs in the trainer's process) OpenMP threads spin: 40 ms a step
        # instead of under 1 ms on two cores.
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            super().run_episode(env, seed)
        finally:
            torch.set_num_threads(threads)

    @torch.no_grad()
    def act(self, obs: dict[str, Any], env: GridNavEnv) -> int:
        out = self.policy.act(self.inputs(obs), self.hidden, self.deterministic, self.generator)
        self.hidden = out.hidden
        action = int(out.action[0])
        self.inputs.record(action)
        return action
