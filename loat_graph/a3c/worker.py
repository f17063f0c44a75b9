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
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import ZonePolicy
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.sim.env import GridNavEnv
from loat_graph.metrics import spl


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


class A3CWorker:
    """Collects ``cfg.algo.rollout`` decisions with a local copy of the policy and returns the
    gradients of the A3C loss (episodes continue across rollouts, bootstrapped by the critic)."""

    def __init__(self, rank: int, cfg: RunConfig, model: ZonePolicy, sampler: EpisodeSampler,
                 graphs: SceneGraphs) -> None:
        self.rank, self.cfg, self.model = rank, cfg, model
        self.sampler, self.graphs = sampler, graphs
        self.zenv: ZoneNavEnv | None = None
        self.obs = None
        torch.manual_seed(cfg.seed * 1000 + rank)

    def _new_episode(self) -> None:
        world, target, start = self.sampler.sample()
        env = GridNavEnv(world, target, start, seed=int(self.sampler.rng.integers(2**31)))
        env.reset()
        graph, prior = self.graphs.get(world.scene.name)
        self.env = env
        self.zenv = ZoneNavEnv(graph, prior, look_around=self.cfg.look_around)
        self.obs = self.zenv.reset(env)
        self.hidden = self.model.initial_hidden(1)

    def rollout(self) -> tuple[torch.Tensor, RolloutStats]:
        """Run one rollout and return (loss tensor with its graph, stats)."""
        a = self.cfg.algo
        if self.zenv is None or self.obs is None:
            self._new_episode()
        self.hidden = (self.hidden[0].detach(), self.hidden[1].detach())
        log_probs, values, entropies, rewards, gammas = [], [], [], [], []
        finished: list[dict] = []
        bootstrap = torch.zeros(())
        for _ in range(a.rollout):
            batch = zone_batch(self.obs, self.zenv.graph)
            out = self.model.act(batch, self.hidden)
            self.hidden = out.hidden
            self.obs, res = self.zenv.step(int(out.action[0]))
            log_probs.append(out.log_prob[0])
            values.append(out.value[0])
            entropies.append(out.entropy[0])
            rewards.append(res.reward)
            gammas.append(float(out.gamma[0, 0]))
            if res.done:
                env = self.env
                finished.append({"success": env.success, "steps": env.steps,
                                 "spl": spl(env.success, env.shortest_path, env.steps),
                                 "scene": env.world.scene.name, "target": env.target})
                self.obs = None
                break
        if self.obs is not None:
            with torch.no_grad():
                bootstrap = self.model.get_value(zone_batch(self.obs, self.zenv.graph), self.hidden)[0]
        loss = a3c_loss(torch.stack(log_probs), torch.stack(values), torch.stack(entropies),
                        torch.tensor(rewards, dtype=torch.float32), bootstrap, a.gamma, a.tau,
                        a.entropy_coef, a.value_coef)
        if not math.isfinite(float(loss.total.detach())):
            raise NonFiniteLoss(f"worker {self.rank}: loss is {float(loss.total)}")
        stats = RolloutStats(len(rewards), float(loss.total.detach()), float(loss.policy.detach()),
                             float(loss.value.detach()), float(loss.entropy.detach()) / len(rewards),
                             sum(gammas) / len(gammas), tuple(finished))
        return loss.total, stats

    def gradients(self) -> tuple[list[torch.Tensor | None], RolloutStats]:
        """Rollout, backward and clip; gradients of the trainable parameters in order."""
        self.model.zero_grad(set_to_none=True)
        loss, stats = self.rollout()
        loss.backward()
        params = [p for p in self.model.parameters() if p.requires_grad]
        norm = torch.nn.utils.clip_grad_norm_(params, self.cfg.algo.max_grad_norm)
        if not torch.isfinite(norm):
            raise NonFiniteLoss(f"worker {self.rank}: gradient norm is {float(norm)} "
                                f"(loss {stats.loss})")
        return [None if p.grad is None else p.grad.detach().clone() for p in params], stats


def worker_seed(cfg: RunConfig, rank: int, restarts: int = 0) -> int:
    return zlib.crc32(f"{cfg.seed}-{rank}-{restarts}".encode())
