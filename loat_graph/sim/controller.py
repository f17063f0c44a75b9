"""The grid controller: walks the shortest action sequence to goal poses, can look around in
place, and issues Done the moment its detector sees the target.

The walk is written once, in :meth:`GridController.go_to`. What a walk *would* do is found by
walking a :class:`Rehearsal`: a ``GridNavEnv`` at a given pose and step count that steps as the
episode does (``GridNavEnv.step_raw``: step accounting, step limit, Done) but sees the target
exactly at the poses of a goal mask, and leaves the real episode untouched (the oracle zone
agent's lookahead, the solvability report).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from loat_graph.sim.env import GridNavEnv, StepResult
from loat_graph.sim.grid import N_HEADINGS, Action
from loat_graph.sim.paths import distance_to_goals
from loat_graph.sim.world import World

MOVES = (
    Action.MOVE_AHEAD,
    Action.ROTATE_LEFT,
    Action.ROTATE_RIGHT,
    Action.LOOK_UP,
    Action.LOOK_DOWN,
)


@dataclass(frozen=True)
class WalkResult:
    """Outcome of one controller call: low-level steps taken and their summed reward."""

    steps: int
    reward: float
    done: bool  # the episode ended (Done issued or step limit)
    success: bool
    arrived: bool
    seen: np.ndarray  # (V,) bool categories detected along the walk


def greedy_action(next_pose: np.ndarray, dist: np.ndarray, pose_id: int) -> int:
    """The first move (in SAVN's action order) that lowers the distance to the goal by one."""
    here = dist[pose_id]
    for a in MOVES:
        if dist[next_pose[pose_id, a]] == here - 1:
            return int(a)
    raise ValueError(f"pose {pose_id} has no move towards the goal (distance {here})")


_MOVE_IDS = np.array([int(a) for a in MOVES])


def tie_broken_moves(next_pose: np.ndarray, dist: np.ndarray, value: np.ndarray) -> np.ndarray:
    """(G, P) int8 the controller's move at every pose toward the goal of each distance row
    ``dist`` (G, P) (actions, no Done; negative where unreachable): among the moves that lower
    the distance by one (every shortest path), the one whose path on to the goal has the largest
    sum of ``value`` (P,) or (G, P) over the poses it passes, the goal included (dynamic
    programming, level by level); ties in SAVN's action order (:data:`MOVES`), so a constant
    ``value`` gives :func:`greedy_action`'s walk. 0 (MoveAhead) at the goal and where it is
    unreachable, as the batched tables' ``greedy_moves``."""
    d = np.atleast_2d(np.asarray(dist)).astype(np.int64)
    g, p = d.shape
    val = np.broadcast_to(np.asarray(value, np.float64), (g, p))
    total = np.where(d == 0, val, -np.inf)
    moves = np.zeros((g, p), np.int8)
    nxt = next_pose[:, _MOVE_IDS]  # (P, 5)
    flat = np.flatnonzero(d.reshape(-1) > 0)
    order = flat[np.argsort(d.reshape(-1)[flat], kind="stable")]
    levels = d.reshape(-1)[order]
    bounds = np.searchsorted(levels, np.arange(1, int(levels.max(initial=0)) + 2))
    tot, mv, dd, vv = total.reshape(-1), moves.reshape(-1), d.reshape(-1), val.reshape(-1)
    for level in range(1, len(bounds)):
        at = order[bounds[level - 1] : bounds[level]]
        if not len(at):
            continue
        row, pose = np.divmod(at, p)
        to = row[:, None] * p + nxt[pose]  # (n, 5) flat indices of the next poses
        cand = np.where(dd[to] == level - 1, tot[to], -np.inf)
        best = cand.max(1)
        pick = (cand >= best[:, None] - 1e-9).argmax(1)
        tot[at] = vv[at] + best
        mv[at] = _MOVE_IDS[pick]
    return moves


class GridController:
    """Walk to goal poses on a ``GridNavEnv``, watching for the target at every pose.

    Args:
        look_around: on arrival, turn a full circle (8 RotateRight) at the current horizon.
        stop_on_target: issue Done as soon as the detector reports the target (default True).
    """

    def __init__(self, look_around: bool = False, stop_on_target: bool = True) -> None:
        self.look_around = look_around
        self.stop_on_target = stop_on_target
        self._cache: dict[tuple[str, bytes], np.ndarray] = {}

    def distances(self, env: GridNavEnv, goal: np.ndarray) -> np.ndarray:
        key = (env.world.scene.name, np.packbits(goal).tobytes())
        dist = self._cache.get(key)
        if dist is None:
            dist = distance_to_goals(
                env.world.graph.next_pose, goal, count_done=False, reverse=env.world.reverse
            )
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = dist
        return dist

    def go_to(
        self,
        env: GridNavEnv,
        goal: np.ndarray | None,
        on_pose: Callable[[int, np.ndarray], object] | None = None,
        dist: np.ndarray | None = None,
        moves: np.ndarray | None = None,
        then: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> WalkResult:
        """Walk from ``env``'s pose to the nearest pose of ``goal`` (P,) bool.

        ``on_pose(pose_id, detected)`` is called at every pose the walk reaches (the zone-level
        environment updates its online graph with it). ``dist``: the goal's distance table
        (actions, no Done), when the caller has it already; then ``goal`` may be None.
        ``moves``: (P,) the move to take at every pose, each one action closer on ``dist``
        (:func:`tie_broken_moves`, ``loat_graph.policy.walks``); None: :func:`greedy_action`.
        ``then``: a second leg's (dist, moves), walked on from where the first ends (the
        ``near_best`` walks, ``WalkTable.legs``); the look around comes after it.
        """
        if dist is None:
            dist = self.distances(env, goal)
        if dist[env.pose_id] < 0:
            raise ValueError(f"{env.world.scene.name}: goal unreachable from pose {env.pose}")
        plan = self.make_walk(env, on_pose)
        for d, m in [(dist, moves)] + ([then] if then is not None else []):
            while not plan.finished and d[env.pose_id] > 0:
                if m is None:
                    plan.step(greedy_action(env.next_pose, d, env.pose_id))
                else:
                    plan.step(int(m[env.pose_id]))
        arrived = not plan.finished
        if arrived and self.look_around:
            for _ in range(N_HEADINGS):
                if plan.finished:
                    break
                plan.step(Action.ROTATE_RIGHT)
        return plan.result(arrived)

    def turn(
        self, env: GridNavEnv, on_pose: Callable[[int, np.ndarray], object] | None = None
    ) -> WalkResult:
        """One RotateRight with the walk's checks at the pose it reaches (the zone environment's
        "nothing left to do here" step). The pose it starts from is not checked again."""
        walk = Walk(env, self.stop_on_target, on_pose, check_start=False)
        walk.step(Action.ROTATE_RIGHT)
        return walk.result(True)

    def make_walk(
        self, env: GridNavEnv, on_pose: Callable[[int, np.ndarray], object] | None = None
    ) -> Walk:
        """The bookkeeping of one walk (subclasses change how a pose is checked)."""
        return Walk(env, self.stop_on_target, on_pose)


class Walk:
    """Bookkeeping of one walk: steps, reward, the categories seen, and the detector's check at
    every pose it reaches. Subclasses change the check (:meth:`check`).

    Args:
        env: the episode walked on.
        stop_on_target: issue Done when the detector reports the target.
        on_pose: called with (pose id, detected) at every pose the walk reaches.
        check_start: check the pose the walk starts from too (else ``seen`` starts empty).
    """

    def __init__(
        self,
        env: GridNavEnv,
        stop_on_target: bool,
        on_pose: Callable[[int, np.ndarray], object] | None = None,
        check_start: bool = True,
    ) -> None:
        self.env, self.stop, self.on_pose = env, stop_on_target, on_pose
        self.steps, self.reward, self.finished, self.success = 0, 0.0, False, False
        if check_start:
            detected = env.detector(env.pose_id)
            self.seen = detected.copy()
            self.check(detected)
        else:
            self.seen = np.zeros(len(env.world.vocab), dtype=bool)

    def check(self, detected: np.ndarray) -> None:
        """At a pose the walk reached (``detected``: what it saw there): Done when the detector
        reports the target. The detector is asked again: the legacy per-call noise draws anew
        (as every released result did)."""
        if (
            self.stop
            and not self.finished
            and self.env.detector(self.env.pose_id)[self.env.target_idx]
        ):
            self.apply(Action.DONE)

    def apply(self, action: int) -> None:
        """Take ``action`` and count it (no check)."""
        res = self.env.step_raw(action)
        self.steps += 1
        self.reward += res.reward
        self.finished = res.terminated or res.truncated
        self.success = res.success

    def look(self) -> np.ndarray:
        """What the detector reports at the current pose, added to ``seen`` and given to
        ``on_pose``."""
        detected = self.env.detector(self.env.pose_id)
        self.seen |= detected
        if self.on_pose is not None:
            self.on_pose(self.env.pose_id, detected)
        return detected

    def step(self, action: int) -> None:
        """Take ``action``, then, unless the episode ended, look and check."""
        self.apply(action)
        if not self.finished:
            self.check(self.look())

    def result(self, arrived: bool) -> WalkResult:
        return WalkResult(self.steps, self.reward, self.finished, self.success, arrived, self.seen)


class GoalSight:
    """A detector that reports the target exactly at the poses of ``goal`` (P,) bool and nothing
    else: the true visibility when ``goal`` is the target's goal mask."""

    def __init__(self, goal: np.ndarray, target_idx: int, n_categories: int) -> None:
        self.goal = goal
        self._rows = np.zeros((2, n_categories), dtype=bool)
        self._rows[1, target_idx] = True
        self._rows.setflags(write=False)

    def __call__(self, pose_id: int) -> np.ndarray:
        return self._rows[int(self.goal[pose_id])]


class Rehearsal(GridNavEnv):
    """A stand-in episode to walk controllers on: at ``pose_id`` after ``steps`` actions, it
    steps as a ``GridNavEnv`` does (its ``step_raw``: the step penalty, the step limit, Done
    succeeding at a ``goal`` pose) and its detector is :class:`GoalSight` of ``goal``. The poses
    it passes are recorded in ``poses`` (one per action, Done not included).

    Args:
        world: the scene's World.
        goal: (P,) bool poses from which the target is seen (and Done succeeds).
        pose_id: where the rehearsal starts.
        steps: actions already taken in the episode.
        max_steps: the step limit (None: no limit).
        target_idx: vocabulary index of the target (what the detector reports at a goal pose).
    """

    def __init__(
        self,
        world: World,
        goal: np.ndarray,
        pose_id: int,
        steps: int = 0,
        max_steps: int | None = None,
        target_idx: int = 0,
    ) -> None:
        # No GridNavEnv.__init__: nothing of a task to set up, only what step_raw and the
        # controllers read.
        self.world, self.next_pose = world, world.graph.next_pose
        self.goal, self.target_idx = goal, int(target_idx)
        self.detector = GoalSight(goal, self.target_idx, len(world.vocab))
        self.max_steps = sys.maxsize if max_steps is None else int(max_steps)
        self.pose_id, self.steps = int(pose_id), int(steps)
        self.done = self.success = self.called_done = False
        self.poses: list[int] = []

    @staticmethod
    def of(env: GridNavEnv, goal: np.ndarray, pose_id: int, steps: int) -> Rehearsal:
        """A rehearsal of ``env``'s episode (its world, target and step limit) from
        (``pose_id``, ``steps``)."""
        return Rehearsal(env.world, goal, pose_id, steps, env.max_steps, env.target_idx)

    def step_raw(self, action: int) -> StepResult:
        res = super().step_raw(action)
        if action != Action.DONE:
            self.poses.append(res.pose_id)
        return res
