"""The low-level baselines on the batched grid environment (``BatchGridNav``): the synchronous
trainers' task (``loat_graph.a3c.sync``: A2C and PPO), HOZ's sub-goal inputs for N poses at
once, and batched greedy evaluation.

Per step the policy reads what :class:`~loat_graph.lowlevel.inputs.EpisodeInputs` gives it one
episode at a time (the detections at the pose, the target, the previous action, and with
``lowlevel.subgoal`` the sub-goal zone's row and scalars), here for all N environments with
numpy (``tests/lowlevel/test_vec.py`` checks them against the per-episode inputs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from loat_graph.a3c.sync import Transition
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.lowlevel.model import NO_ACTION, LowLevelInput, LowLevelPolicy
from loat_graph.lowlevel.subgoal import DIST_SCALE_M, N_SUBGOAL_SCALARS, SubgoalPlanners
from loat_graph.metrics import EpisodeResult, spl
from loat_graph.sim.grid import N_HEADINGS, POSES_PER_CELL
from loat_graph.sim.vec_env import BatchGridNav
from loat_graph.sim.world import load_world


class BatchSubgoals:
    """:meth:`ScenePlanner.inputs <loat_graph.lowlevel.subgoal.ScenePlanner.inputs>` for N
    global poses of a ``BatchGridNav`` at once: the planners' tables stacked per pose, scene
    and room type (zones padded to the largest K).

    Shapes: ``__call__(pose (N,) global ids, target (N,))`` -> rows (N, V) float32, scalars
    (N, N_SUBGOAL_SCALARS) float32.
    """

    def __init__(self, env: BatchGridNav, planners: SubgoalPlanners) -> None:
        scenes = [planners.get(w.scene.name) for w in env.worlds]
        for w, p in zip(env.worlds, scenes, strict=True):
            if p.graph.vocab != w.vocab:
                raise ValueError(
                    f"BatchSubgoals: the zone graph of {w.scene.name} and its world have "
                    "different vocabularies; rebuild the graph cache"
                )
        rooms = sorted({p.graph.room_type for p in scenes})
        k_max = max(p.prior.n_zones for p in scenes)
        v = len(env.vocab)
        self.prior_zone = np.concatenate([p.pose_prior_zone for p in scenes]).astype(np.int64)
        self.pose_scene = np.concatenate(
            [np.full(w.graph.n_poses, i) for i, w in enumerate(env.worlds)]
        )
        local = np.concatenate([np.arange(w.graph.n_poses) for w in env.worlds])
        self.cell_xz = np.concatenate(
            [
                p.cells_xz[np.arange(w.graph.n_poses) // POSES_PER_CELL]
                for w, p in zip(env.worlds, scenes, strict=True)
            ]
        )  # (P, 2)
        self.heading = (local // 2) % N_HEADINGS * (2 * math.pi / N_HEADINGS)  # (P,)
        self.scene_room = np.array([rooms.index(p.graph.room_type) for p in scenes])
        self.anchor_xz = np.zeros((len(scenes), k_max, 2))
        for i, p in enumerate(scenes):  # prior zone -> its scene zone's anchor
            self.anchor_xz[i, : p.prior.n_zones] = p.anchor_xz[p.to_scene]
        n_r = len(rooms)
        self.next_zone = np.full((n_r, v, k_max), -1, dtype=np.int64)
        self.hops = np.zeros((n_r, v, k_max))
        self.target_zone = np.full((n_r, v), -1, dtype=np.int64)
        self.features = np.zeros((n_r, k_max, v), dtype=np.float32)
        self.rows = np.zeros((n_r, k_max, v), dtype=np.float32)
        self.hop_scale = np.ones(n_r)
        for p in scenes:
            r, k = rooms.index(p.graph.room_type), p.prior.n_zones
            self.next_zone[r, :, :k] = p.table.next_zone
            self.hops[r, :, :k] = p.table.hops
            self.target_zone[r] = p.table.target_zone
            self.features[r, :k] = p.features
            self.rows[r, :k] = p.rows
            self.hop_scale[r] = max(k - 1, 1)

    def __call__(self, pose: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.pose_scene[pose]
        r = self.scene_room[s]
        cur = self.prior_zone[pose]
        nxt = self.next_zone[r, target, cur]
        has = nxt >= 0
        z = np.where(has, nxt, 0)
        d = self.anchor_xz[s, z] - self.cell_xz[pose]  # (N, 2): dx, dz
        dist = np.hypot(d[:, 0], d[:, 1])
        rel = np.arctan2(d[:, 0], d[:, 1]) - self.heading[pose]
        moved = dist > 0
        scalars = np.stack(
            [
                np.ones(len(pose)),
                cur == nxt,
                cur == self.target_zone[r, target],
                self.hops[r, target, cur] / self.hop_scale[r],
                self.features[r, z, target],
                np.where(moved, np.sin(rel), 0.0),
                np.where(moved, np.cos(rel), 0.0),
                dist / DIST_SCALE_M,
            ],
            -1,
        )
        scalars = (scalars * has[:, None]).astype(np.float32)
        assert scalars.shape[1] == N_SUBGOAL_SCALARS
        rows = self.rows[r, z] * has[:, None]
        return rows, scalars


def batch_inputs(
    env: BatchGridNav,
    detected: np.ndarray,
    prev_action: np.ndarray,
    subgoals: BatchSubgoals | None = None,
) -> LowLevelInput:
    """The policy's inputs (batch N) at the current poses of ``env``: ``detected`` (N, V) bool
    from its last step, ``prev_action`` (N,) (``NO_ACTION`` at an episode's first step)."""
    x = LowLevelInput(
        torch.from_numpy(detected.astype(np.float32)),
        torch.from_numpy(env.target.copy()),
        torch.from_numpy(np.asarray(prev_action, dtype=np.int64).copy()),
    )
    if subgoals is None:
        return x
    rows, scalars = subgoals(env.pose, env.target)
    return LowLevelInput(
        x.detected, x.target, x.prev_action, torch.from_numpy(rows), torch.from_numpy(scalars)
    )


class LowLevelTask:
    """The synchronous trainer's environment for the low-level baselines: N ``BatchGridNav``
    episodes, one action per step; finished episodes are replaced at once by new training
    episodes (``EpisodeSampler``'s distribution, the environment's generator seeded per rank).

    Args:
        env: the batched environment.  gamma: the discount of one action.
        subgoals: HOZ's sub-goal inputs (None: SAVN's inputs only).
    """

    def __init__(
        self, env: BatchGridNav, gamma: float, subgoals: BatchSubgoals | None = None
    ) -> None:
        self.env, self.subgoals, self.n = env, subgoals, env.n
        self.detected = env.reset()
        self.prev_action = np.full(self.n, NO_ACTION, dtype=np.int64)
        self.discount = np.full(self.n, gamma, dtype=np.float32)
        self.names = [(w.scene.name, t) for w, t in env.pairs]

    @staticmethod
    def from_sampler(
        sampler: EpisodeSampler,
        n: int,
        gamma: float,
        seed: int,
        planners: SubgoalPlanners | None = None,
    ) -> LowLevelTask:
        worlds = list(dict.fromkeys(w for w, _ in sampler.pairs))
        targets = list(dict.fromkeys(t for _, t in sampler.pairs))
        env = BatchGridNav(worlds, targets, n, seed=seed)
        return LowLevelTask(env, gamma, None if planners is None else BatchSubgoals(env, planners))

    def observe(self) -> LowLevelInput:
        """The policy's inputs at the current step of the N episodes."""
        return batch_inputs(self.env, self.detected, self.prev_action, self.subgoals)

    def step(self, actions: np.ndarray) -> Transition:
        env = self.env
        self.detected, reward, terminated, truncated = env.step(actions)
        done = terminated | truncated
        self.prev_action = np.where(done, NO_ACTION, actions).astype(np.int64)
        finished = []
        for i in np.flatnonzero(done).tolist():
            success, steps = bool(env.last_success[i]), int(env.last_steps[i])
            scene, target = self.names[int(env.last_pair[i])]
            finished.append(
                {
                    "success": success,
                    "steps": steps,
                    "spl": spl(success, int(env.last_shortest[i]), steps),
                    "scene": scene,
                    "target": target,
                }
            )
        return Transition(reward.astype(np.float32), self.discount, done, finished)


def evaluate_vec(
    model: LowLevelPolicy,
    episodes: Sequence[EpisodeSpec],
    planners: SubgoalPlanners | None = None,
    n: int = 128,
) -> list[EpisodeResult]:
    """Greedy outcomes of ``model`` on ``episodes``, up to ``n`` stepped in lockstep (the
    outcomes of ``LowLevelAgent`` run by ``run_episodes`` with the exact detector), in the
    order of ``episodes``. One intra-op thread, as the agent (OpenMP threads spin against the
    training workers: 15x slower measured on two busy cores)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _evaluate_vec(model, episodes, planners, n)
    finally:
        torch.set_num_threads(threads)


@torch.no_grad()
def _evaluate_vec(
    model: LowLevelPolicy,
    episodes: Sequence[EpisodeSpec],
    planners: SubgoalPlanners | None,
    n: int,
) -> list[EpisodeResult]:
    model = model.eval()
    worlds = [load_world(s) for s in dict.fromkeys(e.scene for e in episodes)]
    n = min(n, len(episodes))
    env = BatchGridNav(worlds, sorted({e.target for e in episodes}), n)
    subgoals = None
    if model.subgoal:
        if planners is None:
            raise ValueError("evaluate_vec: the policy takes sub-goal inputs; pass planners")
        subgoals = BatchSubgoals(env, planners)
    slot_episode = np.full(n, -1)
    prev = np.full(n, NO_ACTION, dtype=np.int64)
    hidden = model.initial_hidden(n)
    results: list[EpisodeResult | None] = [None] * len(episodes)
    queue = iter(range(len(episodes)))

    def start(i: int) -> None:
        j = next(queue, -1)
        slot_episode[i] = j
        if j >= 0:
            ep = episodes[j]
            env.set_episode(i, ep.scene, ep.target, load_world(ep.scene).graph.pose_id(ep.start))
            if env.shortest[i] != ep.shortest_path:
                raise ValueError(
                    f"episode {ep.id}: file says shortest path {ep.shortest_path}, the "
                    f"simulator computes {env.shortest[i]}"
                )

    for i in range(n):
        start(i)
    detected = env.observe()
    while (slot_episode >= 0).any():
        out = model.act(batch_inputs(env, detected, prev, subgoals), hidden, deterministic=True)
        actions = out.action.numpy()
        _, _, terminated, truncated = env.step(actions)
        done = terminated | truncated
        prev = np.where(done, NO_ACTION, actions).astype(np.int64)
        keep = torch.from_numpy(~done).float()[:, None]
        hidden = (out.hidden[0] * keep, out.hidden[1] * keep)
        for i in np.flatnonzero(done).tolist():
            j = int(slot_episode[i])
            if j >= 0:
                ep = episodes[j]
                success = bool(env.last_success[i])
                results[j] = EpisodeResult.of(
                    ep, success, env.last_steps[i], false_done=bool(terminated[i]) and not success
                )
            start(i)
        detected = env.observe()
    return results  # type: ignore[return-value]
