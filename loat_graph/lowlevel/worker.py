"""A3C worker of the low-level baselines: rollouts of single actions on ``GridNavEnv``.

It subclasses the zone worker only for ``gradients()`` (backward, clipping, the finite-norm
check), so every method's updates are made the same way; rollouts are its own.
"""

from __future__ import annotations

import math

import torch

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.returns import a3c_loss
from loat_graph.a3c.worker import A3CWorker, NonFiniteLoss, RolloutStats
from loat_graph.episodes import EpisodeSampler
from loat_graph.lowlevel.inputs import EpisodeInputs
from loat_graph.lowlevel.model import LowLevelPolicy, stack_inputs
from loat_graph.lowlevel.subgoal import SubgoalPlanners
from loat_graph.metrics import training_record
from loat_graph.sim.env import GridNavEnv


class LowLevelWorker(A3CWorker):
    """Collects up to ``cfg.algo.rollout`` actions with a local copy of the policy (an episode
    continues across rollouts, bootstrapped by the critic; a rollout stops at the episode's end,
    and the next one starts a new episode with a zero LSTM state)."""

    def __init__(
        self,
        rank: int,
        cfg: RunConfig,
        model: LowLevelPolicy,
        sampler: EpisodeSampler,
        planners: SubgoalPlanners | None = None,
    ) -> None:
        super().__init__(rank, cfg, model, sampler, graphs=None)  # type: ignore[arg-type]
        self.planners = planners
        self.env: GridNavEnv | None = None

    def _new_episode(self) -> None:
        world, target, start = self.sampler.sample()
        env = GridNavEnv(world, target, start, seed=int(self.sampler.rng.integers(2**31)))
        self.obs, _ = env.reset()
        self.env = env
        self.inputs = EpisodeInputs(env, self.planners)
        self.hidden = self.model.initial_hidden(1)

    def rollout(self) -> tuple[torch.Tensor, RolloutStats]:
        """Run one rollout and return (loss tensor with its graph, stats)."""
        a = self.cfg.algo
        if self.env is None or self.obs is None:
            self._new_episode()
        env = self.env
        start_hidden = self.hidden = (self.hidden[0].detach(), self.hidden[1].detach())
        inputs, actions, rewards = [], [], []
        finished: list[dict] = []
        bootstrap = torch.zeros(())
        # Act without autograd, then back-propagate through one sequence pass over the rollout
        # (evaluate_sequence): a quarter of the cost of a graph built step by step.
        with torch.no_grad():
            for _ in range(a.rollout):
                x = self.inputs(self.obs)
                out = self.model.act(x, self.hidden)
                self.hidden = out.hidden
                action = int(out.action[0])
                self.obs, reward, terminated, truncated, _ = env.step(action)
                self.inputs.record(action)
                inputs.append(x)
                actions.append(action)
                rewards.append(reward)
                if terminated or truncated:
                    finished.append(training_record(env))
                    self.obs = None
                    break
            if self.obs is not None:
                bootstrap = self.model.get_value(self.inputs(self.obs), self.hidden)[0]
        ev = self.model.evaluate_sequence(stack_inputs(inputs), start_hidden, torch.tensor(actions))
        log_probs, values, entropies = ev.log_prob, ev.value, ev.entropy
        loss = a3c_loss(
            log_probs,
            values,
            entropies,
            torch.tensor(rewards, dtype=torch.float32),
            bootstrap,
            a.gamma,
            a.tau,
            a.entropy_coef,
            a.value_coef,
        )
        if not math.isfinite(float(loss.total.detach())):
            raise NonFiniteLoss(f"worker {self.rank}: loss is {float(loss.total)}")
        n = len(rewards)
        stats = RolloutStats(
            n,
            float(loss.total.detach()),
            float(loss.policy.detach()),
            float(loss.value.detach()),
            float(loss.entropy.detach()) / n,
            0.0,
            tuple(finished),
        )
        return loss.total, stats
