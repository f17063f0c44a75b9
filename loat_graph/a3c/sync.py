"""Synchronous, batched training: A2C and PPO over the rollouts of a batched environment.

One loop, read top to bottom as cleanrl writes it: **rollout** (T steps of N episodes in
lockstep, one batched policy forward per step, under ``no_grad``), **returns** (semi-MDP
GAE: a zone decision that took k low-level actions is discounted by gamma ** k, a low-level
action by gamma), **loss** (A2C's actor-critic loss averaged over the batch, or PPO's clipped
surrogate over minibatches of whole episode streams, re-running the recurrent policy from the
rollout's first hidden state), **step** (gradients averaged over the W worker processes with
``torch.distributed`` (gloo on the loopback), clipped, Adam) and **log** (rank 0 only:
counters, validation, checkpoints).

The loop is the same for every method; a method gives it a :class:`SyncTask` (its batched
environment and the policy's batch of inputs: :class:`ZoneTask` over ``VecZoneEnv`` for the
zone policy, ``loat_graph.lowlevel.vec.LowLevelTask`` over ``BatchGridNav`` for the low-level
baselines, from ``method.make_sync_task``) and a model with ``initial_hidden``, ``act``,
``get_value`` and ``evaluate_actions`` of the same signatures (``ZonePolicy``,
``LowLevelPolicy``).

Every process steps its own N episodes; all start from the same weights and apply the same
averaged gradients, so their models stay equal without sending weights. Worker processes die
with the main process (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import math
import os
import socket
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Protocol

import numpy as np
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch import nn

from loat_graph.a3c.config import A2CConfig, PPOConfig, RunConfig
from loat_graph.a3c.process import die_with_parent
from loat_graph.a3c.returns import gae, policy_value_loss, ppo_loss
from loat_graph.batching import batch_rows, stack_batches
from loat_graph.episodes import EpisodeSampler
from loat_graph.metrics import spl
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables, variant_key

#: The phases of :attr:`SyncTrainer.seconds`, in the loop's order.
PHASES = ("env", "policy", "update", "sync")


@dataclass
class Transition:
    """What one step of N episodes gave (numpy, (N,) each)."""

    reward: np.ndarray  # float: the step's reward (a zone decision's discounted inside it)
    discount: np.ndarray  # float: the discount to the next step (gamma ** actions taken)
    done: np.ndarray  # bool: the episode ended (its slot already holds a new episode)
    finished: list[dict]  # the ended episodes: success, steps, spl (scene, target)


class SyncTask(Protocol):
    """N episodes of one method stepped in lockstep; finished slots get new training episodes
    at once."""

    n: int

    def observe(self) -> Any:
        """The policy's batch of inputs (a dataclass of (N, ...) tensors) for the N episodes."""
        ...

    def step(self, actions: np.ndarray) -> Transition: ...

    def labels(self) -> torch.Tensor | None:
        """(N, K) float targets of the auxiliary loss for the current observation, or None
        (a task without one, or with ``algo.aux_coef`` 0)."""
        ...


class NonFiniteTraining(RuntimeError):
    pass


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class TrainingEpisodes:
    """Fills finished slots of a ``VecZoneEnv`` with new training episodes: a (scene, target)
    pair uniformly, then a start uniformly among the poses that do not see the target (the
    distribution of ``EpisodeSampler``). With ``map_dropout`` p > 0 each episode's map prior
    hides each category with probability p (augmentation against memorising the training
    scenes' maps; validation and evaluation always see the whole map). With ``zone_variants``
    v > 1 each episode's room is mapped by one of v zone graphs, uniformly: the run's own or
    one of the ``ZoneTables`` variants (``variant_key``)."""

    def __init__(
        self,
        sampler: EpisodeSampler,
        seed: int,
        map_dropout: float = 0.0,
        zone_variants: int = 1,
    ) -> None:
        self.pairs = [(w.scene.name, t, w.distances(t)) for w, t in sampler.pairs]
        self.starts = sampler.starts
        self.rng = np.random.default_rng(seed)
        self.map_dropout = float(map_dropout)
        self.zone_variants = int(zone_variants)
        self.slot_dist: dict[int, np.ndarray] = {}  # slot -> its target's (P,) distances

    def fill(self, env: VecZoneEnv, slots: np.ndarray) -> None:
        for i in slots.tolist():
            p = int(self.rng.integers(len(self.pairs)))
            scene, target, dist = self.pairs[p]
            start = int(self.starts[p][self.rng.integers(len(self.starts[p]))])
            if self.zone_variants > 1:  # drawn only then: 1 keeps the episode stream
                j = int(self.rng.integers(self.zone_variants))
                scene = variant_key(scene, j) if j else scene
            hide = None
            if self.map_dropout > 0:  # drawn only then: p = 0 keeps the episode stream
                hide = self.rng.random(env.t.v) < self.map_dropout
            env.reset_one(i, scene, target, start, int(dist[start]), hide=hide, observe=False)
            self.slot_dist[i] = dist
        env.observe_started(slots)  # one batched observation of every new episode's start

    def distances(self, env: VecZoneEnv, slots: np.ndarray | None = None) -> np.ndarray:
        """(n,) float the fewest actions (Done counted) from the pose of each episode in
        ``slots`` (default: all N) to a pose that sees its target; NaN where none can be
        reached. Train scenes' ground truth, for the shaped reward (``progress_reward``) only."""
        slots = np.arange(env.n) if slots is None else np.asarray(slots)
        local = env.pose[slots] - env.t.offset[env.scene[slots]]
        d = np.array(
            [self.slot_dist[i][p] for i, p in zip(slots.tolist(), local.tolist(), strict=True)],
            np.float64,
        )
        return np.where(d < 0, np.nan, d)


class ZoneTask:
    """The zone policy's task: N ``VecZoneEnv`` episodes, one zone decision per step.

    ``progress_reward`` c > 0 adds potential-based shaping to each decision's reward,
    c (d - gamma^k d'), with d, d' the actions to the target before and after the decision's k
    actions and d' = 0 once the episode has ended (``RunConfig.progress_reward``)."""

    def __init__(
        self,
        tables: ZoneTables,
        sampler: EpisodeSampler,
        n: int,
        gamma: float,
        seed: int,
        map_dropout: float = 0.0,
        locate_labels: bool = False,
        zone_variants: int = 1,
        progress_reward: float = 0.0,
    ) -> None:
        self.gamma, self.n, self.locate_labels = gamma, n, locate_labels
        self.progress_reward = float(progress_reward)
        self.env = VecZoneEnv(tables, n, step_gamma=gamma, seed=seed)
        self.episodes = TrainingEpisodes(sampler, seed, map_dropout, zone_variants)
        self.episodes.fill(self.env, np.arange(n))
        #: (N,) each episode's distance to its target now, kept from step to step (shaping only)
        self.dist = self.episodes.distances(self.env) if self.progress_reward > 0 else None

    def observe(self):  # noqa: ANN201 - a ZoneBatch
        return self.env.batch()

    def labels(self) -> torch.Tensor | None:
        """Whether each zone sees the episode's target (training scenes' ground truth)."""
        return (
            torch.from_numpy(self.env.located().astype(np.float32)) if self.locate_labels else None
        )

    def step(self, actions: np.ndarray) -> Transition:
        env = self.env
        res = env.step(actions)
        discount = self.gamma ** res.steps.astype(np.float64)
        reward = res.discounted_reward
        if self.dist is not None:  # before the ended episodes' slots are filled again
            after = self.episodes.distances(env)
            shaping = self.progress_reward * (self.dist - discount * np.where(res.done, 0.0, after))
            reward = reward + np.where(np.isnan(shaping), 0.0, shaping)
            self.dist = after
        ended = np.flatnonzero(res.done)
        finished = [
            {
                "success": bool(env.success[i]),
                "steps": int(env.steps[i]),
                "spl": spl(bool(env.success[i]), int(env.shortest[i]), int(env.steps[i])),
            }
            for i in ended.tolist()
        ]
        if len(ended):
            self.episodes.fill(env, ended)
            if self.dist is not None:
                self.dist[ended] = self.episodes.distances(env, ended)
        return Transition(reward, discount, res.done.copy(), finished)


def minibatch(flat: Any, n_steps: int, n: int, envs: torch.Tensor) -> Any:
    """The episodes ``envs`` of a stacked rollout: ``flat`` (a batch dataclass or a tensor)
    holds T = ``n_steps`` batches of ``n`` episodes time-major (row t * n + i); returns T
    batches of len(envs), time-major (``flat`` itself when ``envs`` is every episode in order,
    A2C's one minibatch: no copy)."""
    if len(envs) == n and torch.equal(envs, torch.arange(n)):
        return flat
    steps = torch.arange(n_steps)[:, None] * n  # (T, 1): the first row of each step
    rows = (steps + envs[None, :]).reshape(-1)
    return flat[rows] if isinstance(flat, torch.Tensor) else batch_rows(flat, rows)


def locate_loss(logits: torch.Tensor, labels: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """The auxiliary target-location loss: binary cross-entropy of the per-zone logits
    against the labels, averaged over the valid zones. Shapes: logits (..., K), labels (..., K)
    float, valid (..., K) bool -> a scalar."""
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none")
    mask = valid.float()
    return (bce * mask).sum() / mask.sum().clamp_min(1.0)


@dataclass
class Rollout:
    """T steps of N episodes (time-major)."""

    obs: list[Any]  # T batches of N
    actions: torch.Tensor  # (T, N) long
    log_probs: torch.Tensor  # (T, N)
    values: torch.Tensor  # (T, N)
    rewards: torch.Tensor  # (T, N) rewards discounted inside each decision
    discounts: torch.Tensor  # (T, N) gamma ** k_t
    dones: torch.Tensor  # (T, N) bool
    starts: torch.Tensor  # (T, N) bool: an episode starts at t (LSTM state reset before it)
    hidden0: tuple[torch.Tensor, torch.Tensor]  # (N, H) each
    bootstrap: torch.Tensor  # (N,) value after the last decision
    gamma: float  # mean fusion weight over the rollout (0 for a model without fusion)
    episodes: list[dict]
    labels: torch.Tensor | None = None  # (T * N, K) auxiliary targets, time-major, or None


class SyncTrainer:
    """The loop of one process (rank) of a synchronous run."""

    def __init__(
        self,
        cfg: RunConfig,
        model: nn.Module,
        optimizer: torch.optim.Optimizer,
        make_task: Callable[[int], SyncTask],
        rank: int = 0,
        world_size: int = 1,
        start_decisions: int = 0,
    ) -> None:
        a = cfg.algo
        assert isinstance(a, A2CConfig)
        self.cfg, self.a, self.model, self.opt = cfg, a, model, optimizer
        self.rank, self.world_size = rank, world_size
        self.params = [p for p in model.parameters() if p.requires_grad]
        seed = zlib.crc32(f"{cfg.seed}-{rank}".encode())
        self.task = make_task(seed)
        self.torch_gen = torch.Generator().manual_seed(seed)
        self.hidden = model.initial_hidden(self.task.n)
        self.start = torch.ones(self.task.n, dtype=torch.bool)
        self.decisions = start_decisions  # the run's, equal on every rank (same batch sizes)
        #: Seconds this process spent in each phase (habitat-baselines' env-time / pth-time):
        #: ``env`` the task's steps and observations, ``policy`` the rollout's forward passes,
        #: ``update`` returns, loss, backward and step, ``sync`` waiting in the collectives
        #: (the gradient all-reduce and the stop flag: their latency and the other ranks'
        #: lag). Read by the run's summary (``phase_seconds``, rank 0's).
        self.seconds = dict.fromkeys(PHASES, 0.0)

    # -- rollout ---------------------------------------------------------------------------
    @torch.no_grad()
    def rollout(self) -> Rollout:
        a, task = self.a, self.task
        obs, acts, logps, vals, rews, discs, dones, starts, gammas = ([] for _ in range(9))
        labels: list[torch.Tensor] = []
        finished: list[dict] = []
        hidden0 = self.hidden
        aux = a.aux_coef > 0
        env_s = policy_s = 0.0
        for _ in range(a.rollout):
            t0 = time.perf_counter()
            batch = task.observe()
            if aux:
                labels.append(task.labels())  # of this observation, before the slots refill
            t1 = time.perf_counter()
            out = self.model.act(batch, self.hidden, generator=self.torch_gen)
            t2 = time.perf_counter()
            tr = task.step(out.action.numpy())
            env_s += time.perf_counter() - t2 + t1 - t0
            policy_s += t2 - t1
            done = torch.from_numpy(tr.done)
            obs.append(batch)
            acts.append(out.action)
            logps.append(out.log_prob)
            vals.append(out.value)
            rews.append(torch.from_numpy(tr.reward).float())
            discs.append(torch.from_numpy(tr.discount).float())
            dones.append(done)
            starts.append(self.start)
            fusion = getattr(out, "gamma", None)  # LOAT's fusion weight; the low-level has none
            gammas.append(0.0 if fusion is None else float(fusion.mean()))
            keep = (~done).float()[:, None]
            self.hidden = (out.hidden[0] * keep, out.hidden[1] * keep)
            self.start = done
            finished.extend(tr.finished)
        t0 = time.perf_counter()
        last = task.observe()
        t1 = time.perf_counter()
        bootstrap = self.model.get_value(last, self.hidden)
        self.seconds["env"] += env_s + t1 - t0
        self.seconds["policy"] += policy_s + time.perf_counter() - t1
        return Rollout(
            obs,
            torch.stack(acts),
            torch.stack(logps),
            torch.stack(vals),
            torch.stack(rews),
            torch.stack(discs),
            torch.stack(dones),
            torch.stack(starts),
            hidden0,
            bootstrap,
            sum(gammas) / len(gammas),
            finished,
            torch.cat(labels) if aux else None,
        )

    # -- returns, loss, step -----------------------------------------------------------------
    def update(self, ro: Rollout) -> dict:
        t0, sync0 = time.perf_counter(), self.seconds["sync"]
        a = self.a
        if a.anneal_lr:  # linear to 0 over the budget, set before the update (cleanrl)
            frac = max(0.0, 1.0 - self.decisions / a.total_decisions)
            for group in self.opt.param_groups:
                group["lr"] = a.lr * frac
        self.decisions += a.rollout * self.task.n * self.world_size
        adv = gae(ro.rewards, ro.values, ro.bootstrap, ro.discounts, a.tau, ro.dones)  # (T, N)
        returns = adv + ro.values
        n = self.task.n
        if isinstance(a, PPOConfig):
            epochs, groups = a.epochs, a.minibatches
        else:
            epochs, groups = 1, 1
        stats = []
        flat = stack_batches(ro.obs)  # (T * N) time-major, stacked once for every minibatch
        for _ in range(epochs):
            perm = torch.randperm(n, generator=self.torch_gen) if groups > 1 else torch.arange(n)
            for mb in torch.tensor_split(perm, groups):
                obs = minibatch(flat, len(ro.obs), n, mb)  # (T * B) time-major
                h0 = (ro.hidden0[0][mb], ro.hidden0[1][mb])
                out = self.model.evaluate_actions(obs, ro.actions[:, mb], h0, ro.starts[:, mb])
                aux = None
                if ro.labels is not None:
                    labels = minibatch(ro.labels, len(ro.obs), n, mb)  # (T * B, K)
                    aux = locate_loss(out.locate.reshape(labels.shape), labels, obs.valid)
                if isinstance(a, PPOConfig):
                    loss = ppo_loss(
                        out.log_prob,
                        ro.log_probs[:, mb],
                        adv[:, mb],
                        returns[:, mb],
                        out.value,
                        out.entropy,
                        a.clip,
                        a.entropy_coef,
                        a.value_coef,
                        a.normalize_advantages,
                    )
                else:
                    adv_mb = adv[:, mb]
                    if a.normalize_advantages and adv_mb.numel() > 1:
                        adv_mb = (adv_mb - adv_mb.mean()) / (adv_mb.std() + 1e-8)
                    loss = policy_value_loss(
                        out.log_prob,
                        adv_mb,
                        returns[:, mb],
                        out.value,
                        out.entropy,
                        a.entropy_coef,
                        a.value_coef,
                        "mean",
                    )
                total = loss.total if aux is None else loss.total + a.aux_coef * aux
                if not math.isfinite(float(total.detach())):
                    raise NonFiniteTraining(f"rank {self.rank}: loss is {float(total.detach())}")
                self.opt.zero_grad(set_to_none=True)
                total.backward()
                self._average_gradients()
                norm = torch.nn.utils.clip_grad_norm_(self.params, a.max_grad_norm)
                if not torch.isfinite(norm):
                    raise NonFiniteTraining(f"rank {self.rank}: gradient norm is {float(norm)}")
                self.opt.step()
                stats.append(
                    (
                        float(total.detach()),
                        float(loss.policy.detach()),
                        float(loss.value.detach()),
                        float(loss.entropy.detach()),
                    )
                )
        m = np.mean(stats, 0)
        self.seconds["update"] += time.perf_counter() - t0 - (self.seconds["sync"] - sync0)
        return {"loss": m[0], "policy_loss": m[1], "value_loss": m[2], "entropy": m[3]}

    def _average_gradients(self) -> None:
        if self.world_size == 1:
            return
        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in self.params]
        flat = torch.cat([g.reshape(-1) for g in grads])
        self._all_reduce(flat)
        flat /= self.world_size
        i = 0
        for p, g in zip(self.params, grads, strict=True):
            p.grad = flat[i : i + g.numel()].view_as(g)
            i += g.numel()

    def should_stop(self, stop: bool) -> bool:
        """Rank 0's decision, shared with every rank (all of them stop at the same update)."""
        if self.world_size == 1:
            return stop
        flag = torch.tensor([1.0 if stop else 0.0])
        self._all_reduce(flag, dist.ReduceOp.MAX)
        return bool(flag.item() > 0)

    def _all_reduce(self, tensor: torch.Tensor, op: dist.ReduceOp = dist.ReduceOp.SUM) -> None:
        """``dist.all_reduce`` in place, its wait counted in the ``sync`` phase."""
        t0 = time.perf_counter()
        dist.all_reduce(tensor, op=op)
        self.seconds["sync"] += time.perf_counter() - t0


def _worker(
    rank: int,
    world_size: int,
    port: int,
    cfg: RunConfig,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    make_task: Callable[[int], SyncTask],
    start_decisions: int,
) -> None:
    die_with_parent()
    torch.set_num_threads(1)
    dist.init_process_group(
        "gloo",
        init_method=f"tcp://127.0.0.1:{port}",
        rank=rank,
        world_size=world_size,
        timeout=timedelta(seconds=900),
    )
    trainer = SyncTrainer(cfg, model, optimizer, make_task, rank, world_size, start_decisions)
    try:
        while not trainer.should_stop(False):
            trainer.update(trainer.rollout())
    except NonFiniteTraining:
        os._exit(3)
    finally:
        dist.destroy_process_group()


def train_sync(
    cfg: RunConfig,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    make_task: Callable[[int], SyncTask],
    run,
) -> None:  # noqa: ANN001 - _Run
    """Run A2C/PPO until ``run.done()``; ``run`` (rank 0) logs, validates and checkpoints.
    ``make_task(seed)`` builds a rank's batched environment (in that rank's process)."""
    start = int(run.counters["decisions"])  # a resumed run continues its lr schedule
    from loat_graph.a3c.worker import RolloutStats

    a = cfg.algo
    world_size = a.workers if a.backend == "local" else 1
    procs = []
    if world_size > 1:
        port = free_port()
        ctx = mp.get_context("fork")
        for r in range(1, world_size):
            p = ctx.Process(
                target=_worker,
                daemon=True,
                args=(r, world_size, port, cfg, model, optimizer, make_task, start),
            )
            p.start()
            procs.append(p)
        dist.init_process_group(
            "gloo",
            init_method=f"tcp://127.0.0.1:{port}",
            rank=0,
            world_size=world_size,
            timeout=timedelta(seconds=900),
        )
    try:
        trainer = SyncTrainer(cfg, model, optimizer, make_task, 0, world_size, start)
        run.phase_seconds = trainer.seconds  # rank 0's, read by the summary
        while not trainer.should_stop(run.done()):
            ro = trainer.rollout()  # 1. rollout
            losses = trainer.update(ro)  # 2-4. returns, loss, step
            decisions = a.rollout * trainer.task.n * world_size  # 5. log
            run.on_stats(
                RolloutStats(
                    decisions,
                    losses["loss"],
                    losses["policy_loss"],
                    losses["value_loss"],
                    losses["entropy"],
                    ro.gamma,
                    tuple(ro.episodes),
                )
            )
            run.periodic()
    finally:
        if world_size > 1:
            dist.destroy_process_group()
            for p in procs:
                p.join(timeout=10)
                if p.is_alive():
                    p.kill()
