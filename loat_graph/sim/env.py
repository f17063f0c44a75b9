"""Low-level object navigation as a ``gymnasium.Env`` (one scene, one target per episode).

Observation: ``detected`` (V,) bool categories the detector reports at the current pose,
``pose`` (the pose id; ``env.pose`` gives the Pose record) and ``target`` (vocabulary index).
Reward (SAVN): -0.01 per step, +5 instead on a successful Done. Done ends the episode whatever
it finds (SAVN's strict Done); the episode is truncated at the step limit (100, 200 in living rooms).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from loat_graph.scenes import Pose
from loat_graph.sim.detector import (
    PROB_SCALE,
    detection_positions,
    detection_table,
    noisy_detections,
)
from loat_graph.sim.grid import N_ACTIONS, Action
from loat_graph.sim.world import World

STEP_PENALTY = -0.01
SUCCESS_REWARD = 5.0


def eligible_pairs(worlds: Sequence[World], targets: Sequence[str]) -> list[tuple[World, str]]:
    """(world, category) pairs where the category is a target and visible from some pose."""
    pairs = []
    for w in worlds:
        eligible = set(w.eligible_categories())
        pairs.extend((w, t) for t in targets if t in eligible)
    return pairs


def valid_starts(world: World, target: str) -> np.ndarray:
    """Pose ids from which no target instance is visible (and the target can be reached)."""
    d = world.distances(target)
    return np.flatnonzero(d > 1)


@dataclass(frozen=True)
class StepResult:
    """What one low-level step did (used by the controller and the zone-level environment)."""

    pose_id: int
    reward: float
    terminated: bool
    truncated: bool
    success: bool


class Detector:
    """The online detector: the precomputed exact table, or the noise model of the world's
    ``DetectorConfig.noise`` keyed by (episode seed, pose), plus the legacy per-call misses and
    false alarms (``miss_prob``, ``false_positive_prob``).

    With the noise model, the report at a pose is a function of ``seed`` and the pose alone
    (:func:`~loat_graph.sim.detector.noisy_detections`): every method meets the same reports on
    the same episode, however often and in whatever order it looks. Reports are memoised per
    pose for the episode and returned read-only.

    Args:
        world: the scene's World.
        rng: the episode's random stream (legacy noise only).
        seed: the episode seed that keys the noise model.
    """

    def __init__(self, world: World, rng: np.random.Generator, seed: int | None = None) -> None:
        self.world = world
        self.table = world.visibility.categories
        self.miss = world.detector.miss_prob
        self.fp = world.detector.false_positive_prob
        self.model = world.detector.noise
        self.legacy = self.miss > 0 or self.fp > 0
        self.noisy = self.legacy or self.model is not None
        self.rng = rng
        self._probs = None if self.model is None else detection_table(world, self.model)
        self._memo: dict[int, np.ndarray] = {}
        self.seed = seed

    @property
    def seed(self) -> int | None:
        return self._seed

    @seed.setter
    def seed(self, value: int | None) -> None:
        self._seed = None if value is None else int(value)
        self._memo = {}

    def __call__(self, pose_id: int) -> np.ndarray:
        row = self.table[pose_id]
        if not self.noisy:
            return row
        if self.model is not None:
            row = self._memo.get(pose_id)
            if row is None:
                if self._seed is None:
                    raise ValueError(
                        "Detector: the noise model needs an episode seed (GridNavEnv "
                        "seeds it from its seed or reset(seed=...))"
                    )
                row = noisy_detections(self._probs, np.array([pose_id]), np.array([self._seed]))[0]
                row.setflags(write=False)
                self._memo[pose_id] = row
        if self.legacy:
            r = self.rng.random(row.shape[0])
            row = np.where(row, r >= self.miss, r < self.fp)
        return row

    def report_probability(self, pose_id: int) -> np.ndarray:
        """(V,) float the noise model's probability of a report at ``pose_id`` (the exact
        detector: 1 where visible, 0 elsewhere); a confidence to give with each report."""
        if self.model is None:
            return self.table[pose_id].astype(np.float64)
        return self._probs.prob[pose_id].astype(np.float64) / PROB_SCALE

    def positions(self, pose_id: int, detected: np.ndarray | None = None) -> np.ndarray:
        """(V, 2) estimated (x, z) of the categories reported at ``pose_id`` (NaN elsewhere):
        instance centres, with the noise model's position noise
        (:func:`~loat_graph.sim.detector.detection_positions`)."""
        if detected is None:
            detected = self(pose_id)
        return detection_positions(
            self.world, self.model, pose_id, detected, 0 if self._seed is None else self._seed
        )


class GridNavEnv(gym.Env):
    """Navigate to any instance of ``target`` in ``world`` and issue Done where it is visible.

    Args:
        world: the scene's World (pose graph, visibility).
        target: target category (must be eligible in the scene).
        start: start Pose; None samples one uniformly among poses not seeing the target.
        max_steps: step limit (default: the protocol's for the room type).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        world: World,
        target: str,
        start: Pose | None = None,
        max_steps: int | None = None,
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.next_pose = world.graph.next_pose
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        v = len(world.vocab)
        self.observation_space = gym.spaces.Dict(
            {
                "detected": gym.spaces.MultiBinary(v),
                "pose": gym.spaces.Discrete(world.graph.n_poses),
                "target": gym.spaces.Discrete(v),
            }
        )
        self.max_steps = max_steps or world.max_steps
        self._np_random = np.random.default_rng(seed)
        if seed is None and world.detector.noise is not None:
            seed = int(self._np_random.integers(2**31))
        self.detector = Detector(world, self._np_random, seed)
        self._fresh_seed = True  # the first reset keeps the constructor's noise seed
        self.called_done = False
        self._set_task(target, start)

    def _set_task(self, target: str, start: Pose | None) -> None:
        self.target = target
        self.target_idx = self.world.target_index(target)
        self.goal = self.world.goal_mask(target)
        self.start = start
        self.start_id = None if start is None else self.world.graph.pose_id(start)
        if self.start_id is not None and self.goal[self.start_id]:
            raise ValueError(f"start {start} already sees {target} in {self.world.scene.name}")

    @property
    def pose(self) -> Pose:
        return self.world.graph.pose(self.pose_id)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
            self.detector.rng = self._np_random
            self.detector.seed = seed
        elif not self._fresh_seed and self.detector.model is not None:
            self.detector.seed = int(self._np_random.integers(2**31))  # a new episode, new noise
        self._fresh_seed = False
        options = options or {}
        if "target" in options or "start" in options:
            self._set_task(options.get("target", self.target), options.get("start"))
        if self.start_id is None:
            self.pose_id = int(self._np_random.choice(np.flatnonzero(~self.goal)))
        else:
            self.pose_id = self.start_id
        self.steps = 0
        self.done = False
        self.success = False
        self.called_done = False  # Done was issued (a failed Done is a false Done)
        self.shortest_path = int(self.world.distances(self.target)[self.pose_id])
        return self._obs(), {"shortest_path": self.shortest_path}

    def _obs(self) -> dict[str, Any]:
        # A copy: the noise-free detector returns a row of the shared visibility table, and a
        # caller may keep observations (gymnasium's check_env). step_raw stays copy-free.
        return {
            "detected": self.detector(self.pose_id).copy(),
            "pose": self.pose_id,
            "target": self.target_idx,
        }

    def step(self, action: int):
        res = self.step_raw(int(action))
        info: dict[str, Any] = {}
        if res.terminated or res.truncated:
            info = {
                "success": res.success,
                "steps": self.steps,
                "shortest_path": self.shortest_path,
            }
        return self._obs(), res.reward, res.terminated, res.truncated, info

    def step_raw(self, action: int) -> StepResult:
        """One step without building the observation (the controller's fast path)."""
        if self.done:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        self.steps += 1
        if action == Action.DONE:
            self.success = bool(self.goal[self.pose_id])
            self.done = self.called_done = True
            return StepResult(
                self.pose_id,
                SUCCESS_REWARD if self.success else STEP_PENALTY,
                True,
                False,
                self.success,
            )
        self.pose_id = int(self.next_pose[self.pose_id, action])
        self.done = self.steps >= self.max_steps
        return StepResult(self.pose_id, STEP_PENALTY, False, self.done, False)
