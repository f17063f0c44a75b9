"""The zone-level environment: one decision picks a zone of the scene's zone graph and the grid
controller walks there, action by action, stopping with Done when the target is detected.

Choosing a zone walks to its anchor pose. Choosing the zone the agent already stands at the
anchor of (or has reached before) starts a *local search*: the controller walks to the nearest
cell of that zone not yet visited in the episode and turns a full circle there. This reaches
targets that no anchor walk sees (the protocol's "zone-level agents" note). A decision's reward
is the sum of its step rewards; SR and SPL count low-level actions, as for every agent.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from loat_graph.graph import OnlineZoneGraph, ZoneGraph
from loat_graph.sim.controller import GridController
from loat_graph.sim.detector_confirm import ConfirmingController, ConfirmState, Reperception
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import POSES_PER_CELL, Action
from loat_graph.sim.paths import distance_to_goals
from loat_graph.sim.world import World

_ANCHOR_DIST: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def anchor_distances(graph: ZoneGraph, world: World) -> np.ndarray:
    """(K, P) int32 actions from every pose to each zone's anchor pose (memoised per graph)."""
    dist = _ANCHOR_DIST.get(graph)
    if dist is None:
        goals = np.zeros((graph.n_zones, graph.n_poses), dtype=bool)
        goals[np.arange(graph.n_zones), graph.anchor_pose] = True
        dist = np.stack(
            [
                distance_to_goals(world.graph.next_pose, g, count_done=False, reverse=world.reverse)
                for g in goals
            ]
        )
        _ANCHOR_DIST[graph] = dist
    return dist


@dataclass(frozen=True)
class ZoneObs:
    """What a zone-level agent sees before a decision (K zones, V categories).

    Attributes:
        features: (K, V) float32 online zone features (map prior + what was detected).
        present: (V,) bool categories in the map (recorded offline or detected so far).
        agent_zone: the zone of the agent's pose.
        visited: (K,) bool zones whose anchor was reached or that were searched.
        anchor_dist: (K,) float actions from the current pose to each anchor, / 100.
        prior_target: (K,) float the room-type prior's frequency of the target in each zone.
        valid: (K,) bool zones that may be chosen.
        target: vocabulary index of the target.
        step_fraction: low-level steps taken / step limit.
        seen_fraction: share of the vocabulary detected so far in the episode.
    """

    features: np.ndarray
    present: np.ndarray
    agent_zone: int
    visited: np.ndarray
    anchor_dist: np.ndarray
    prior_target: np.ndarray
    valid: np.ndarray
    target: int
    step_fraction: float
    seen_fraction: float


@dataclass(frozen=True)
class DecisionResult:
    reward: float
    steps: int
    done: bool
    success: bool


class ZoneNavEnv:
    """Zone-level episodes on top of a ``GridNavEnv`` (which keeps the low-level bookkeeping).

    Args:
        graph: the scene's offline zone graph (never mutated).
        prior_features: (K, V) the room-type prior's features matched to this scene's zones
            (zeros when no prior is used).
        look_around: turn a full circle on arriving at an anchor (default off, as the protocol).
        alpha: HOZ's online update rate.
        reperception: confirm a target report before Done and forget reports that later views
            contradict (:class:`~loat_graph.sim.detector_confirm.Reperception`; default off).
    """

    def __init__(
        self,
        graph: ZoneGraph,
        prior_features: np.ndarray | None = None,
        look_around: bool = False,
        alpha: float = 0.5,
        reperception: Reperception | None = None,
    ) -> None:
        self.graph = graph
        self.reperception = reperception or Reperception()
        self.online = OnlineZoneGraph(
            graph, alpha=alpha, forget_after=self.reperception.forget_after
        )
        k, v = graph.features.shape
        self.prior = np.zeros((k, v), np.float32) if prior_features is None else prior_features
        self.confirm: ConfirmState | None = None
        self._turner: ConfirmingController | None = None
        if self.reperception.confirms:
            self.confirm = ConfirmState(self.reperception)
            self._turner = ConfirmingController(self.confirm, look_around)
            self.controller: GridController = self._turner
            self.search: GridController = ConfirmingController(self.confirm, look_around=True)
        else:
            self.controller = GridController(look_around=look_around)
            self.search = GridController(look_around=True)
        k = graph.n_zones
        self.zone_cells = [np.unique(graph.members(z) // POSES_PER_CELL) for z in range(k)]

    def reset(self, env: GridNavEnv) -> ZoneObs:
        if env.world.scene.name != self.graph.scene:
            raise ValueError(
                f"zone graph of {self.graph.scene} used on scene {env.world.scene.name}"
            )
        self.env = env
        self.online.reset()
        if self.confirm is not None:
            self.confirm.reset()
        n_cells = len(self.graph.cells)
        self.visited_cells = np.zeros(n_cells, dtype=bool)
        self.visited = np.zeros(self.graph.n_zones, dtype=bool)
        self._dist = anchor_distances(self.graph, env.world)  # (K, P)
        self._observe(env.pose_id, env.detector(env.pose_id))
        return self.observation()

    def _observe(self, pose_id: int, detected: np.ndarray) -> int:
        self.visited_cells[pose_id // POSES_PER_CELL] = True
        if self.online.forget_after:
            return self.online.update(
                pose_id, detected, self.env.detector.positions(pose_id, detected)
            )
        return self.online.update(pose_id, detected)

    def observation(self) -> ZoneObs:
        env, g = self.env, self.graph
        pid = env.pose_id
        zone = g.zone_of(pid)
        dist = self._dist[:, pid].astype(np.float32)
        valid = ~(self._exhausted() & (dist == 0))
        if not valid.any():
            valid[:] = True
        feats = self.online.features
        return ZoneObs(
            features=feats,
            present=(feats > 0).any(0) | self.online.seen,
            agent_zone=zone,
            visited=self.visited.copy(),
            anchor_dist=dist / 100.0,
            prior_target=self.prior[:, env.target_idx].astype(np.float32),
            valid=valid,
            target=env.target_idx,
            step_fraction=env.steps / env.max_steps,
            seen_fraction=float(self.online.seen.mean()),
        )

    def _exhausted(self) -> np.ndarray:
        return np.array([self.visited_cells[c].all() for c in self.zone_cells])

    def step(self, zone: int) -> tuple[ZoneObs | None, DecisionResult]:
        """Walk to ``zone`` (or search it); returns the next observation (None when done)."""
        env = self.env
        if not 0 <= zone < self.graph.n_zones:
            raise ValueError(f"zone {zone} out of range for {self.graph.n_zones} zones")
        steps0 = env.steps
        reward = 0.0
        at_anchor = self._dist[zone][env.pose_id] == 0
        if at_anchor or (self.visited[zone] and self.graph.zone_of(env.pose_id) == zone):
            unvisited = self.zone_cells[zone][~self.visited_cells[self.zone_cells[zone]]]
            goal = np.zeros(self.graph.n_poses, dtype=bool)
            for c in unvisited:
                goal[c * POSES_PER_CELL : (c + 1) * POSES_PER_CELL] = True
            walker, dist = (self.search if goal.any() else None), None
        else:
            goal, walker, dist = None, self.controller, self._dist[zone]
        if walker is not None:
            res = walker.go_to(env, goal, on_pose=self._observe, dist=dist)
            reward += res.reward
        if env.steps == steps0 and not env.done:  # nothing left to do there: still costs a step
            if self._turner is not None:  # the same turn, with re-perception's checks
                reward += self._turner.turn(env, on_pose=self._observe).reward
            else:
                reward += env.step_raw(Action.ROTATE_RIGHT).reward
                self._observe(env.pose_id, env.detector(env.pose_id))
                if env.detector(env.pose_id)[env.target_idx] and not env.done:
                    reward += env.step_raw(Action.DONE).reward
        self.visited[zone] = True
        done = env.done
        result = DecisionResult(reward, env.steps - steps0, done, env.success)
        return (None if done else self.observation()), result
