"""One A3C worker: rollouts of zone-level decisions on training episodes, and their gradients.

The same ``A3CWorker`` runs inline (``backend=single``), in a torch.multiprocessing process
(``local``) or inside a Ray actor (``ray``); only where its gradients go differs.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import torch

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.returns import a3c_loss
from loat_graph.episodes import EpisodeSampler
from loat_graph.metrics import training_record
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import ZoneBatch, ZonePolicy
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.sim.env import GridNavEnv


@dataclass(frozen=True)
class RolloutStats:
    decisions: int
    loss: float
    policy_loss: float
    value_loss: float
    entropy: float
    gamma: float
    episodes: tuple[dict, ...]  # finished episodes: success, spl, steps, scene, target


class NonFiniteLoss(RuntimeError):
    pass


@dataclass
class _Episode:
    env: GridNavEnv
    zenv: ZoneNavEnv
    obs: object


class A3CWorker:
    """Collects ``cfg.algo.rollout`` decisions on each of ``cfg.algo.envs_per_worker`` episodes
    stepped in lockstep (their policy calls batched) and returns the gradients of the A3C loss.
    Episodes continue across rollouts, bootstrapped by the critic; a finished episode is
    replaced at once, its LSTM state reset with ``(1 - done) * state``."""

    def __init__(
        self,
        rank: int,
        cfg: RunConfig,
        model: ZonePolicy,
        sampler: EpisodeSampler,
        graphs: SceneGraphs,
    ) -> None:
        self.rank, self.cfg, self.model = rank, cfg, model
        self.sampler, self.graphs = sampler, graphs
        self.episodes: list[_Episode] | None = None
        self.obs = None
        torch.manual_seed(cfg.seed * 1000 + rank)

    def _new_episode(self) -> _Episode:
        world, target, start = self.sampler.sample()
        env = GridNavEnv(world, target, start, seed=int(self.sampler.rng.integers(2**31)))
        env.reset()
        graph, prior = self.graphs.get(world.scene.name)
        walks = None
        if self.cfg.walk_goal != "anchor":
            walks = self.graphs.scene_walks(world.scene.name, self.cfg.walk_goal)
        zenv = ZoneNavEnv(graph, prior, look_around=self.cfg.look_around, walks=walks)
        return _Episode(env, zenv, zenv.reset(env))

    def _batch(self) -> ZoneBatch:
        return ZoneBatch.stack([zone_batch(e.obs, e.zenv.graph) for e in self.episodes])

    def rollout(self) -> tuple[torch.Tensor, RolloutStats]:
        """Run one rollout and return (loss tensor with its graph, stats)."""
        a = self.cfg.algo
        n = a.envs_per_worker
        if self.episodes is None:
            self.episodes = [self._new_episode() for _ in range(n)]
            self.hidden = self.model.initial_hidden(n)
        self.hidden = (self.hidden[0].detach(), self.hidden[1].detach())
        log_probs, values, entropies, rewards, dones, gammas = [], [], [], [], [], []
        finished: list[dict] = []
        for _ in range(a.rollout):
            out = self.model.act(self._batch(), self.hidden)  # (n,) each
            step_rewards, step_dones = [], []
            for i, (ep, zone) in enumerate(zip(self.episodes, out.action.tolist(), strict=True)):
                ep.obs, res = ep.zenv.step(int(zone))
                step_rewards.append(res.reward)
                step_dones.append(res.done)
                if res.done:
                    env = ep.env
                    finished.append(training_record(env))
                    self.episodes[i] = self._new_episode()
            done = torch.tensor(step_dones)
            keep = (~done).float()[:, None]
            self.hidden = (out.hidden[0] * keep, out.hidden[1] * keep)
            log_probs.append(out.log_prob)
            values.append(out.value)
            entropies.append(out.entropy)
            rewards.append(torch.tensor(step_rewards, dtype=torch.float32))
            dones.append(done)
            gammas.append(float(out.gamma.mean()))
        with torch.no_grad():
            bootstrap = self.model.get_value(self._batch(), self.hidden)  # (n,)
        loss = a3c_loss(
            torch.stack(log_probs),
            torch.stack(values),
            torch.stack(entropies),
            torch.stack(rewards),
            bootstrap,
            a.gamma,
            a.tau,
            a.entropy_coef,
            a.value_coef,
            dones=torch.stack(dones),
        )
        if not math.isfinite(float(loss.total.detach())):
            raise NonFiniteLoss(f"worker {self.rank}: loss is {float(loss.total.detach())}")
        decisions = a.rollout * n
        stats = RolloutStats(
            decisions,
            float(loss.total.detach()),
            float(loss.policy.detach()),
            float(loss.value.detach()),
            float(loss.entropy.detach()) / decisions,
            sum(gammas) / len(gammas),
            tuple(finished),
        )
        return loss.total, stats

    def gradients(self) -> tuple[list[torch.Tensor | None], RolloutStats]:
        """Rollout, backward and clip; gradients of the trainable parameters in order."""
        self.model.zero_grad(set_to_none=True)
        loss, stats = self.rollout()
        loss.backward()
        params = [p for p in self.model.parameters() if p.requires_grad]
        norm = torch.nn.utils.clip_grad_norm_(params, self.cfg.algo.max_grad_norm)
        if not torch.isfinite(norm):
            raise NonFiniteLoss(
                f"worker {self.rank}: gradient norm is {float(norm)} (loss {stats.loss})"
            )
        return [None if p.grad is None else p.grad.detach().clone() for p in params], stats


def worker_seed(cfg: RunConfig, rank: int, restarts: int = 0) -> int:
    return zlib.crc32(f"{cfg.seed}-{rank}-{restarts}".encode())
