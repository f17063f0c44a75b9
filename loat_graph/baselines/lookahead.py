"""Predicting what a zone-level decision will do, without stepping the environment.

:func:`simulate_decision` replays the rules of :meth:`ZoneNavEnv.step
<loat_graph.policy.zone_env.ZoneNavEnv.step>` on the pose graph's tables (anchor walk, local
search of a zone's unvisited cells, the one-step turn when there is nothing left to do) and says
after how many low-level actions a set of goal poses first comes into view. The oracle zone agent
uses it to look a few decisions ahead; a test checks it against the real environment, action by
action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loat_graph.policy.zone_env import ZoneNavEnv, anchor_distances
from loat_graph.sim.controller import greedy_action
from loat_graph.sim.grid import N_HEADINGS, POSES_PER_CELL, Action


@dataclass(frozen=True)
class ZoneState:
    """What decides a decision's outcome: the pose, the zones and cells visited, the steps taken.

    Attributes:
        pose: current pose id.
        visited: (K,) bool zones chosen before (the environment's ``visited``).
        visited_cells: (N,) bool cells reached in the episode.
        steps: low-level actions taken so far.
    """

    pose: int
    visited: np.ndarray
    visited_cells: np.ndarray
    steps: int

    @staticmethod
    def of(zenv: ZoneNavEnv) -> ZoneState:
        """The current state of a running zone environment (copies, so it can be stepped on)."""
        return ZoneState(
            int(zenv.env.pose_id),
            zenv.visited.copy(),
            zenv.visited_cells.copy(),
            int(zenv.env.steps),
        )


@dataclass(frozen=True)
class Outcome:
    """What a decision would do.

    Attributes:
        poses: the pose after each low-level action, in order (Done not included).
        sees: number of actions after which a goal pose is reached (0: already there), or None.
        state: the state after the decision (when ``sees`` is set: at the pose that sees, before
            the Done; the caller adds the Done's step).
        truncated: the step limit ended the decision before it finished.
    """

    poses: tuple[int, ...]
    sees: int | None
    state: ZoneState
    truncated: bool


def valid_zones(zenv: ZoneNavEnv, state: ZoneState) -> np.ndarray:
    """(K,) bool zones the environment lets the agent choose in ``state`` (as its observation:
    every zone but an exhausted one whose anchor the agent stands at)."""
    dist = anchor_distances(zenv.graph, zenv.env.world)[:, state.pose]  # (K,)
    exhausted = np.array([state.visited_cells[c].all() for c in zenv.zone_cells])
    valid = ~(exhausted & (dist == 0))
    return valid if valid.any() else np.ones_like(valid)


def simulate_decision(zenv: ZoneNavEnv, state: ZoneState, zone: int, goal: np.ndarray) -> Outcome:
    """The outcome of choosing ``zone`` in ``state``, with ``goal`` (P,) bool the poses from which
    the episode would end in success (the target's visibility; exact for the exact detector).

    The rules are those of ``ZoneNavEnv.step`` and ``GridController.go_to``: at the zone's anchor,
    or inside a zone chosen before, walk to the nearest unvisited cell of the zone and turn a full
    circle there; elsewhere walk to the anchor (and turn around if the environment looks around on
    arrival); when there is nothing to do, turn right once. Every walk stops the moment a goal
    pose is reached, and at the environment's step limit.
    """
    env, graph = zenv.env, zenv.graph
    next_pose = env.world.graph.next_pose
    anchor = anchor_distances(graph, env.world)
    pose, steps = state.pose, state.steps
    cells = state.visited_cells.copy()
    visited = state.visited.copy()
    visited[zone] = True
    poses: list[int] = []

    def finish(sees: int | None, truncated: bool = False) -> Outcome:
        return Outcome(tuple(poses), sees, ZoneState(pose, visited, cells, steps), truncated)

    if goal[pose]:
        return finish(0)
    if anchor[zone, pose] == 0 or (state.visited[zone] and graph.zone_of(pose) == zone):
        members = zenv.zone_cells[zone]
        unvisited = members[~cells[members]]
        if len(unvisited):
            mask = np.zeros(graph.n_poses, dtype=bool)
            for c in unvisited:
                mask[c * POSES_PER_CELL : (c + 1) * POSES_PER_CELL] = True
            dist, look = zenv.search.distances(env, mask), zenv.search.look_around
        else:
            dist, look = None, False
    else:
        dist, look = anchor[zone], zenv.controller.look_around
    plan: list[int] = []
    if dist is not None:
        p = pose
        while dist[p] > 0:
            a = greedy_action(next_pose, dist, p)
            plan.append(a)
            p = int(next_pose[p, a])
        plan += [Action.ROTATE_RIGHT] * (N_HEADINGS if look else 0)
    if not plan:
        plan = [Action.ROTATE_RIGHT]
    for a in plan:
        pose = int(next_pose[pose, a])
        steps += 1
        poses.append(pose)
        cells[pose // POSES_PER_CELL] = True
        if steps >= env.max_steps:
            return finish(None, truncated=True)
        if goal[pose]:
            return finish(len(poses))
    return finish(None)
