"""The zone-level environment: one decision picks a zone of the scene's zone graph and the grid
controller walks there, action by action, stopping with Done when the target is detected.

Choosing a zone walks to its *walk goal*: its anchor pose (``walk_goal=anchor``, HOZ's and the
default), or, with ``walk_goal=pose_model``, the zone's pose the shipped pose model rates most
likely to see the episode's target from the map (:func:`~loat_graph.baselines.pose_belief.
pose_walk_goals`; non-privileged); ``pose_model_ties`` and ``near`` change the path and, for
``near``, the end pose with where the agent stands; ``near_best`` walks on from ``near``'s end
to ``pose_model``'s goal (:mod:`loat_graph.policy.walks`). Everything
below that says "anchor" means the walk goal.
Choosing the zone the agent already stands at the walk goal of (or has reached before) starts a
*local search*: the controller walks to the nearest
cell of that zone not yet visited in the episode and turns a full circle there. This reaches
targets that no anchor walk sees (the protocol's "zone-level agents" note). A decision's reward
is the sum of its step rewards; SR and SPL count low-level actions, as for every agent.

The rules live once, in :class:`ZoneRules` (which zones may be chosen, what a decision does);
``ZoneNavEnv`` applies them to the episode, and the oracle's lookahead
(:mod:`loat_graph.baselines.lookahead`) applies them to copies of its state on a
:class:`~loat_graph.sim.controller.Rehearsal` of the episode.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from loat_graph.graph import OnlineZoneGraph, ZoneGraph
from loat_graph.policy.walks import SceneWalks, WalkTable
from loat_graph.sim.controller import GridController, WalkResult
from loat_graph.sim.detector_confirm import ConfirmingController, ConfirmState, Reperception
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import POSES_PER_CELL
from loat_graph.sim.paths import distance_to_goals
from loat_graph.sim.world import World

_POSE_DIST: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_ANCHOR_DIST: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def pose_distances(graph: ZoneGraph, world: World, pose_id: int) -> np.ndarray:
    """(P,) int32 actions from every pose to ``pose_id`` (-1 where unreachable; memoised per
    graph and pose, never to be mutated)."""
    rows = _POSE_DIST.setdefault(graph, {})
    d = rows.get(int(pose_id))
    if d is None:
        goal = np.zeros(graph.n_poses, dtype=bool)
        goal[int(pose_id)] = True
        d = distance_to_goals(world.graph.next_pose, goal, count_done=False, reverse=world.reverse)
        d.setflags(write=False)
        rows[int(pose_id)] = d
    return d


def goal_distances(graph: ZoneGraph, world: World, goals: np.ndarray) -> np.ndarray:
    """(K, P) int32 actions from every pose to each zone's walk goal ``goals`` (K,) pose ids."""
    return np.stack([pose_distances(graph, world, g) for g in np.asarray(goals)])


def anchor_distances(graph: ZoneGraph, world: World) -> np.ndarray:
    """(K, P) int32 actions from every pose to each zone's anchor pose (memoised per graph)."""
    dist = _ANCHOR_DIST.get(graph)
    if dist is None:
        dist = goal_distances(graph, world, graph.anchor_pose)
        _ANCHOR_DIST[graph] = dist
    return dist


def check_walk_goals(graph: ZoneGraph, goals: np.ndarray) -> np.ndarray:
    """``goals`` (K, V) int64, each zone's walk goal for every category, checked: one pose of
    that zone per entry (a ``ValueError`` naming the scene otherwise)."""
    goals = np.asarray(goals)
    k, v = graph.features.shape
    if goals.shape != (k, v) or goals.dtype.kind not in "iu":
        raise ValueError(
            f"walk goals of {graph.scene}: expected ({k}, {v}) pose ids, got "
            f"{goals.shape} {goals.dtype}"
        )
    inside = (goals >= 0) & (goals < graph.n_poses)
    if not inside.all() or (graph.pose_zone[goals] != np.arange(k)[:, None]).any():
        raise ValueError(f"walk goals of {graph.scene}: a goal is not a pose of its zone")
    return goals


def zone_cells(graph: ZoneGraph) -> tuple[np.ndarray, ...]:
    """The cell ids of each zone (sorted)."""
    return tuple(np.unique(graph.members(z) // POSES_PER_CELL) for z in range(graph.n_zones))


def cell_poses(cells: np.ndarray, n_poses: int) -> np.ndarray:
    """(P,) bool the poses of ``cells`` (cell ids)."""
    goal = np.zeros(n_poses, dtype=bool)
    goal.reshape(-1, POSES_PER_CELL)[cells] = True
    return goal


@dataclass(frozen=True, eq=False)
class ZoneRules:
    """The zone environment's rules over one scene (its tables are never mutated).

    The episode's state they read is the pose, ``visited`` (K,) bool (zones chosen before) and
    ``visited_cells`` (N,) bool (cells reached in the episode); pass copies to look ahead.

    Attributes:
        graph: the scene's offline zone graph.
        anchor_dist: (K, P) actions from every pose to each zone's walk goal (its anchor by
            default, :func:`anchor_distances`; :func:`goal_distances`).
        zone_cells: the cell ids of each zone.
        moves: (K, P) int8 the walks' action at every pose (``WalkTable.moves``); None: the
            controller's greedy action on ``anchor_dist``.
        legs: the walks' two legs (``WalkTable.legs``, ``near_best``); ``anchor_dist`` is then
            their sum along the walk.
    """

    graph: ZoneGraph
    anchor_dist: np.ndarray
    zone_cells: tuple[np.ndarray, ...]
    moves: np.ndarray | None = None
    legs: tuple[WalkTable, WalkTable] | None = None

    @staticmethod
    def of(
        graph: ZoneGraph, table: WalkTable, cells: tuple[np.ndarray, ...] | None = None
    ) -> ZoneRules:
        """The rules of ``graph`` with the walks of ``table`` (:class:`~loat_graph.policy.
        walks.WalkTable`); ``cells``: the graph's :func:`zone_cells`, when the caller has them
        already."""
        cells = zone_cells(graph) if cells is None else cells
        return ZoneRules(graph, table.dist, cells, moves=table.moves, legs=table.legs)

    @property
    def table(self) -> WalkTable:
        """The walks these rules take (:class:`~loat_graph.policy.walks.WalkTable`)."""
        return WalkTable(self.anchor_dist, self.moves, self.legs)

    def end(self, zone: int, pose_id: int, next_pose: np.ndarray) -> int:
        """The pose a walk to ``zone`` from ``pose_id`` ends at (``next_pose``: (P, 6) the
        scene's transitions)."""
        return self.table.end(zone, pose_id, next_pose)

    def coverage(self, visited_cells: np.ndarray) -> np.ndarray:
        """(K,) float32 share of each zone's cells reached (1 for a zone without cells)."""
        return np.array(
            [visited_cells[c].mean() if len(c) else 1.0 for c in self.zone_cells], np.float32
        )

    def exhausted(self, visited_cells: np.ndarray) -> np.ndarray:
        """(K,) bool zones with no cell left to reach (a local search finds nothing new)."""
        return np.array([visited_cells[c].all() for c in self.zone_cells])

    def valid(self, pose_id: int, visited_cells: np.ndarray) -> np.ndarray:
        """(K,) bool zones that may be chosen at ``pose_id``: every zone but an exhausted one whose
        anchor the agent stands at (all of them when that leaves none)."""
        valid = ~(self.exhausted(visited_cells) & (self.anchor_dist[:, pose_id] == 0))
        return valid if valid.any() else np.ones_like(valid)

    def decide(
        self,
        env: GridNavEnv,
        zone: int,
        visited: np.ndarray,
        visited_cells: np.ndarray,
        controller: GridController,
        search: GridController,
        on_pose: Callable[[int, np.ndarray], object] | None = None,
    ) -> WalkResult:
        """One decision's low-level actions on ``env``: at ``zone``'s anchor, or inside ``zone``
        when it was chosen before, ``search`` walks to the nearest of its unreached cells (and
        turns around there), or, with none left, ``controller`` turns right once; elsewhere
        ``controller`` walks to the anchor. Updates ``visited`` and ``visited_cells`` in place
        (every pose reached marks its cell); ``on_pose(pose_id, detected)`` sees each pose."""
        if not 0 <= zone < self.graph.n_zones:
            raise ValueError(f"zone {zone} out of range for {self.graph.n_zones} zones")

        def reach(pose_id: int, detected: np.ndarray) -> None:
            visited_cells[pose_id // POSES_PER_CELL] = True
            if on_pose is not None:
                on_pose(pose_id, detected)

        kind, goal = self.plan(zone, env.pose_id, visited, visited_cells)
        if kind == "search":
            res = search.go_to(env, goal, on_pose=reach)
        elif kind == "turn":
            res = controller.turn(env, on_pose=reach)
        else:
            (dist, moves), *then = self.table.rows(zone)
            res = controller.go_to(
                env, None, on_pose=reach, dist=dist, moves=moves, then=then[0] if then else None
            )
        visited[zone] = True
        return res

    def plan(
        self, zone: int, pose_id: int, visited: np.ndarray, visited_cells: np.ndarray
    ) -> tuple[str, np.ndarray | None]:
        """What choosing ``zone`` at ``pose_id`` does, without doing it: ``("anchor", None)``
        (walk to the zone's anchor), ``("search", goal)`` (at its anchor, or inside a zone chosen
        before: walk to the nearest of ``goal``, the (P,) bool poses of its unreached cells) or
        ``("turn", None)`` (no cell of it left: turn right once). The runtime's
        ``Navigator`` follows the same plan step by step."""
        if not 0 <= zone < self.graph.n_zones:
            raise ValueError(f"zone {zone} out of range for {self.graph.n_zones} zones")
        if self.anchor_dist[zone, pose_id] == 0 or (
            visited[zone] and self.graph.zone_of(pose_id) == zone
        ):
            cells = self.zone_cells[zone]
            unreached = cells[~visited_cells[cells]]
            if len(unreached):
                return "search", cell_poses(unreached, self.graph.n_poses)
            return "turn", None
        return "anchor", None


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
        coverage: (K,) float share of each zone's cells reached in the episode.
        chosen: (K,) float times each zone was chosen in the episode.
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
    coverage: np.ndarray
    chosen: np.ndarray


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
        walks: the scene's walks for every target (:meth:`~loat_graph.policy.graphs.
            SceneGraphs.scene_walks`, any ``walk_goal``); None: to the anchors.
    """

    def __init__(
        self,
        graph: ZoneGraph,
        prior_features: np.ndarray | None = None,
        look_around: bool = False,
        alpha: float = 0.5,
        reperception: Reperception | None = None,
        walks: SceneWalks | None = None,
    ) -> None:
        if walks is not None and walks.graph is not graph:
            raise ValueError(f"ZoneNavEnv: walks of {walks.graph.scene} given for {graph.scene}")
        self.graph = graph
        self.walks = walks
        self.reperception = reperception or Reperception()
        self.online = OnlineZoneGraph(
            graph, alpha=alpha, forget_after=self.reperception.forget_after
        )
        k, v = graph.features.shape
        self.prior = np.zeros((k, v), np.float32) if prior_features is None else prior_features
        self.confirm: ConfirmState | None = None
        if self.reperception.confirms:
            self.confirm = ConfirmState(self.reperception)
            self.controller: GridController = ConfirmingController(self.confirm, look_around)
            self.search: GridController = ConfirmingController(self.confirm, look_around=True)
        else:
            self.controller = GridController(look_around=look_around)
            self.search = GridController(look_around=True)
        self.zone_cells = zone_cells(graph)

    def reset(self, env: GridNavEnv) -> ZoneObs:
        if env.world.scene.name != self.graph.scene:
            raise ValueError(
                f"zone graph of {self.graph.scene} used on scene {env.world.scene.name}"
            )
        self.env = env
        self.online.reset()
        if self.confirm is not None:
            self.confirm.reset()
        if self.walks is not None:
            table = self.walks.table(env.target_idx)
        else:
            table = WalkTable(anchor_distances(self.graph, env.world))
        self.rules = ZoneRules.of(self.graph, table, self.zone_cells)
        self._dist = self.rules.anchor_dist  # (K, P)
        self.visited_cells = np.zeros(len(self.graph.cells), dtype=bool)
        self.visited = np.zeros(self.graph.n_zones, dtype=bool)
        self.chosen = np.zeros(self.graph.n_zones, dtype=np.float32)
        self.visited_cells[env.pose_id // POSES_PER_CELL] = True
        self._observe(env.pose_id, env.detector(env.pose_id))
        return self.observation()

    def _observe(self, pose_id: int, detected: np.ndarray) -> int:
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
        feats = self.online.features
        return ZoneObs(
            features=feats,
            present=(feats > 0).any(0) | self.online.seen,
            agent_zone=zone,
            visited=self.visited.copy(),
            anchor_dist=dist / 100.0,
            prior_target=self.prior[:, env.target_idx].astype(np.float32),
            valid=self.rules.valid(pid, self.visited_cells),
            target=env.target_idx,
            step_fraction=env.steps / env.max_steps,
            seen_fraction=float(self.online.seen.mean()),
            coverage=self.rules.coverage(self.visited_cells),
            chosen=self.chosen.copy(),
        )

    def step(self, zone: int) -> tuple[ZoneObs | None, DecisionResult]:
        """Walk to ``zone`` (or search it, :meth:`ZoneRules.decide`); returns the next observation
        (None when done)."""
        env = self.env
        steps0 = env.steps
        res = self.rules.decide(
            env, zone, self.visited, self.visited_cells, self.controller, self.search, self._observe
        )
        self.chosen[zone] += 1
        done = env.done
        result = DecisionResult(res.reward, env.steps - steps0, done, env.success)
        return (None if done else self.observation()), result
