"""A vectorised batch of low-level navigation environments over many scenes (numpy only).

All scenes' transition and visibility tables are concatenated with pose offsets, so one step of
N environments is a handful of array operations. Finished environments reset automatically to a
new training episode (a (scene, target) pair uniformly, then a start that does not see the target).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from loat_graph.sim.env import STEP_PENALTY, SUCCESS_REWARD, eligible_pairs, valid_starts
from loat_graph.sim.grid import Action
from loat_graph.sim.world import World


class BatchGridNav:
    """N low-level navigation environments stepped together.

    Args:
        worlds: scenes to sample episodes from.
        targets: target categories (pairs where a target is not eligible are skipped).
        n_envs: batch size N.
    Shapes:
        step(actions (N,) int) -> detected (N, V) bool, reward (N,), terminated (N,), truncated (N,)
    """

    def __init__(
        self, worlds: Sequence[World], targets: Sequence[str], n_envs: int, seed: int = 0
    ) -> None:
        self.pairs = eligible_pairs(worlds, targets)
        if not self.pairs:
            raise ValueError("BatchGridNav: no eligible (scene, target) pair")
        offsets, total = {}, 0
        for w in worlds:
            offsets[w.scene.name] = total
            total += w.graph.n_poses
        self.next_pose = np.concatenate(
            [w.graph.next_pose + offsets[w.scene.name] for w in worlds]
        ).astype(np.int64)
        self.categories = np.concatenate([w.visibility.categories for w in worlds])
        self.vocab = worlds[0].vocab
        self.pair_target = np.array([self.vocab.index(t) for _, t in self.pairs])
        self.pair_steps = np.array([w.max_steps for w, _ in self.pairs])
        self.pair_starts = [valid_starts(w, t) + offsets[w.scene.name] for w, t in self.pairs]
        self.pair_dist = [w.distances(t) for w, t in self.pairs]
        self.pair_offset = np.array([offsets[w.scene.name] for w, _ in self.pairs])
        self.n = n_envs
        self.rng = np.random.default_rng(seed)
        self.pose = np.zeros(n_envs, dtype=np.int64)
        self.pair = np.zeros(n_envs, dtype=np.int64)
        self.target = np.zeros(n_envs, dtype=np.int64)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self.max_steps = np.zeros(n_envs, dtype=np.int64)
        self.shortest = np.zeros(n_envs, dtype=np.int64)

    def _reset_envs(self, idx: np.ndarray) -> None:
        pairs = self.rng.integers(len(self.pairs), size=len(idx))
        for i, p in zip(idx.tolist(), pairs.tolist(), strict=True):
            starts = self.pair_starts[p]
            pose = starts[self.rng.integers(len(starts))]
            self.pose[i] = pose
            self.shortest[i] = self.pair_dist[p][pose - self.pair_offset[p]]
        self.pair[idx] = pairs
        self.target[idx] = self.pair_target[pairs]
        self.max_steps[idx] = self.pair_steps[pairs]
        self.steps[idx] = 0

    def reset(self) -> np.ndarray:
        self._reset_envs(np.arange(self.n))
        return self.categories[self.pose]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every environment; finished ones are reset before the observation is returned."""
        actions = np.asarray(actions)
        self.steps += 1
        done_action = actions == Action.DONE
        success = done_action & self.categories[self.pose, self.target]
        self.pose = np.where(done_action, self.pose, self.next_pose[self.pose, actions])
        reward = np.where(success, SUCCESS_REWARD, STEP_PENALTY)
        terminated = done_action
        truncated = ~terminated & (self.steps >= self.max_steps)
        self.last_success = success
        finished = np.flatnonzero(terminated | truncated)
        if len(finished):
            self._reset_envs(finished)
        return self.categories[self.pose], reward, terminated, truncated
