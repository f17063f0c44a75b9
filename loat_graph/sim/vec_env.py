"""A vectorised batch of low-level navigation environments over many scenes (numpy only).

All scenes' transition and visibility tables are concatenated with pose offsets, so one step of
N environments is a handful of array operations. Finished environments reset automatically to a
new training episode with the distribution of ``loat_graph.episodes.EpisodeSampler`` (a
(scene, target) pair uniformly, then a start uniformly among the poses that do not see the
target), drawn from the environment's own seeded generator; :meth:`BatchGridNav.set_episode`
puts a given episode (an evaluation episode, a test's) in a slot instead.

The rules are :class:`~loat_graph.sim.env.GridNavEnv`'s with the exact detector (the
precomputed visibility table): -0.01 per step, +5 instead on a Done where the target is
visible, Done ends the episode whatever it finds, truncation at the room type's step limit
(``tests/sim/test_vec_env.py`` checks them step for step).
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
        worlds: scenes to sample episodes from (one vocabulary).
        targets: target categories (pairs where a target is not eligible are skipped).
        n_envs: batch size N.
        seed: seed of the episode sampling.
    Attributes (per environment, (N,)): ``pose`` (global pose id: the scene's pose id plus
        ``offset[scene]``), ``target`` (vocabulary index), ``pair`` (index in ``pairs``),
        ``steps``, ``max_steps``, ``shortest`` (actions to a pose seeing the target, counting
        Done). After :meth:`step`, ``last_success``, ``last_steps``, ``last_shortest`` and
        ``last_pair`` hold the values before the reset of the environments that finished.
    Shapes:
        step(actions (N,) int) -> detected (N, V) bool, reward (N,), terminated (N,), truncated (N,)
    """

    def __init__(
        self, worlds: Sequence[World], targets: Sequence[str], n_envs: int, seed: int = 0
    ) -> None:
        self.pairs = eligible_pairs(worlds, targets)
        if not self.pairs:
            raise ValueError("BatchGridNav: no eligible (scene, target) pair")
        self.worlds = list(worlds)
        self.offset: dict[str, int] = {}
        total = 0
        for w in worlds:
            self.offset[w.scene.name] = total
            total += w.graph.n_poses
        self.n_poses = total
        self.next_pose = np.concatenate(
            [w.graph.next_pose + self.offset[w.scene.name] for w in worlds]
        ).astype(np.int64)
        self.categories = np.concatenate([w.visibility.categories for w in worlds])
        self.vocab = worlds[0].vocab
        if any(w.vocab != self.vocab for w in worlds):
            raise ValueError("BatchGridNav: the worlds have different vocabularies")
        self.pair_index = {(w.scene.name, t): i for i, (w, t) in enumerate(self.pairs)}
        self.pair_target = np.array([self.vocab.index(t) for _, t in self.pairs])
        self.pair_steps = np.array([w.max_steps for w, _ in self.pairs])
        self.pair_offset = np.array([self.offset[w.scene.name] for w, _ in self.pairs])
        self.pair_starts = [valid_starts(w, t) + self.offset[w.scene.name] for w, t in self.pairs]
        self.pair_dist = [w.distances(t) for w, t in self.pairs]
        self.n = n_envs
        self.rng = np.random.default_rng(seed)
        self.pose = np.zeros(n_envs, dtype=np.int64)
        self.pair = np.zeros(n_envs, dtype=np.int64)
        self.target = np.zeros(n_envs, dtype=np.int64)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self.max_steps = np.zeros(n_envs, dtype=np.int64)
        self.shortest = np.zeros(n_envs, dtype=np.int64)
        self.last_success = np.zeros(n_envs, dtype=bool)
        self.last_steps = np.zeros(n_envs, dtype=np.int64)
        self.last_shortest = np.zeros(n_envs, dtype=np.int64)
        self.last_pair = np.zeros(n_envs, dtype=np.int64)

    def _reset_envs(self, idx: np.ndarray) -> None:
        pairs = self.rng.integers(len(self.pairs), size=len(idx))
        for i, p in zip(idx.tolist(), pairs.tolist(), strict=True):
            starts = self.pair_starts[p]
            self._place(i, p, int(starts[self.rng.integers(len(starts))]))

    def _place(self, i: int, p: int, pose: int) -> None:
        self.pose[i] = pose
        self.pair[i] = p
        self.target[i] = self.pair_target[p]
        self.max_steps[i] = self.pair_steps[p]
        self.shortest[i] = self.pair_dist[p][pose - self.pair_offset[p]]
        self.steps[i] = 0

    def set_episode(self, i: int, scene: str, target: str, pose_id: int) -> None:
        """Start environment ``i`` on a given episode (``pose_id``: the scene's own pose id,
        one that does not see the target)."""
        p = self.pair_index.get((scene, target))
        if p is None:
            raise ValueError(f"BatchGridNav: ({scene}, {target}) is not one of its pairs")
        pose = self.offset[scene] + int(pose_id)
        if self.categories[pose, self.pair_target[p]]:
            raise ValueError(f"BatchGridNav: pose {pose_id} of {scene} already sees {target}")
        self._place(i, p, pose)

    def local_pose(self) -> np.ndarray:
        """(N,) the scene's own pose id of every environment."""
        return self.pose - self.pair_offset[self.pair]

    def observe(self) -> np.ndarray:
        """(N, V) bool the detector's report at every environment's pose (read-only rows of the
        shared table; copy before writing)."""
        return self.categories[self.pose]

    def reset(self) -> np.ndarray:
        self._reset_envs(np.arange(self.n))
        return self.observe()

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
            self.last_steps[finished] = self.steps[finished]
            self.last_shortest[finished] = self.shortest[finished]
            self.last_pair[finished] = self.pair[finished]
            self._reset_envs(finished)
        return self.observe(), reward, terminated, truncated
