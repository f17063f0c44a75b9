"""Where the controller's walk to a zone goes (``walk_goal``): the pose it ends at and the
shortest path it takes there. One scene's walks for one target are a :class:`WalkTable`, (K, P)
tables the zone environments read (``ZoneRules``, the batched ``ZoneTables``, the runtime's
``Navigator``), so every environment walks alike.

``walk_goal`` values:

- ``anchor`` (HOZ's, the default): the zone's anchor pose, along the controller's first shortest
  path in SAVN's action order (MoveAhead first, LookUp and LookDown last);
- ``pose_model``: the zone's pose the shipped pose model rates most likely to see the target
  from the map (:func:`~loat_graph.baselines.pose_belief.pose_walk_goals`), the same path rule;
- ``pose_model_ties``: the same goal and the same number of actions, the tie between shortest
  paths broken by the largest sum of the pose model's probabilities over the poses passed
  (:func:`~loat_graph.sim.controller.tie_broken_moves`);
- ``near``: the end pose depends on where the agent stands: among the zone's
  :data:`NEAR_CANDIDATES` poses of highest probability p (ties as ``pose_model``'s goals break
  them, so one candidate is its goal), the one maximising p - :data:`NEAR_COST` * d, d the
  actions from the agent's pose; paths tie-broken as ``pose_model_ties``;
- ``near_best``: ``near``'s walk, and, where it ends without seeing the target, on to the zone's
  ``pose_model`` goal along ``pose_model_ties``'s path (a walk in two legs,
  :attr:`WalkTable.legs`). Choosing the zone again from ``near``'s end walks the second leg,
  so the zone's most likely pose is not left unvisited after a nearer one failed.

Every value reads only the map (the pose model's out-of-fold probabilities for a train scene),
never the true visibility. The ``near`` choice is made at every pose, so a walk needs no state:
walking one action toward the chosen pose raises its score by exactly NEAR_COST and any other
candidate's by at most that, so the choice stays the same along the walk (scores are compared
as integers, in units of 2**-20, so the argument holds exactly), and a walk from pose q takes
exactly ``dist[q]`` actions. ``scripts/walk_paths.py`` measured these walks zero-shot before
they were a setting (docs/training.md, "Where a walk passes and where it ends"); local searches
inside a zone keep the greedy walk to their nearest unreached cell.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from loat_graph.graph import ZoneGraph
from loat_graph.sim.controller import greedy_action, tie_broken_moves
from loat_graph.sim.paths import distances_to_poses
from loat_graph.sim.world import World

#: where a walk to a zone ends and which path it takes (module docstring).
WALK_GOALS = ("anchor", "pose_model", "pose_model_ties", "near", "near_best")
#: the walk goals whose tables need the target's pose probabilities.
BELIEF_WALKS = ("pose_model_ties", "near", "near_best")
#: ``near``: the candidate poses per zone (those of highest probability) and the weight of an
#: action against the probability (picked on the trainer's val episodes, docs/training.md).
NEAR_CANDIDATES = 16
NEAR_COST = 0.01
_UNITS = 2**20  # the near score's integer units: p and the cost rounded to 2**-20
TABLE_VERSION = 1


@dataclass(frozen=True)
class WalkTable:
    """One scene's walks to its zones for one target (K zones, P poses).

    Attributes:
        dist: (K, P) int32 actions from every pose to where a walk to each zone ends (-1 where
            unreachable); 0 at the walk's end.
        moves: (K, P) int8 the action a walk takes at every pose, each one action closer on
            ``dist`` (on the first leg's ``dist`` for a walk in two legs); None: the
            controller's greedy action on ``dist``.
        legs: a walk in two legs (``near_best``): the first leg's table, then, from where it
            ends, the second's; ``dist`` is their sum along the walk (:func:`two_legs`).
    """

    dist: np.ndarray
    moves: np.ndarray | None = None
    legs: tuple[WalkTable, WalkTable] | None = None

    def rows(self, zone: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """The walks to ``zone``, leg by leg in walk order: each leg's (P,) distances and (P,)
        moves (None: greedy)."""
        return [
            (leg.dist[zone], None if leg.moves is None else leg.moves[zone])
            for leg in self.legs or (self,)
        ]

    def walk(
        self, zone: int, pose_id: int, next_pose: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray | None, int]]:
        """A walk to ``zone`` from ``pose_id``, leg by leg: each leg's :meth:`rows` and the
        pose it ends at (``next_pose``: (P, 6) the scene's transitions)."""
        if self.dist[zone, pose_id] < 0:
            raise ValueError(f"zone {zone}: unreachable from pose {pose_id}")
        out = []
        for d, m in self.rows(zone):
            while d[pose_id] > 0:
                a = greedy_action(next_pose, d, pose_id) if m is None else int(m[pose_id])
                pose_id = int(next_pose[pose_id, a])
            out.append((d, m, pose_id))
        return out

    def end(self, zone: int, pose_id: int, next_pose: np.ndarray) -> int:
        """The pose a walk to ``zone`` from ``pose_id`` ends at (``next_pose``: (P, 6) the
        scene's transitions)."""
        return self.walk(zone, pose_id, next_pose)[-1][2]

    def ends(self, next_pose: np.ndarray) -> np.ndarray:
        """(K, P) int64 the pose each walk ends at (-1 where unreachable), all at once; needs
        ``moves`` and one leg."""
        if self.moves is None or self.legs is not None:
            raise ValueError("WalkTable.ends: needs one leg with moves")
        k, p = self.dist.shape
        pose = np.broadcast_to(np.arange(p), (k, p)).copy()
        rows = np.arange(k)[:, None]
        for _ in range(int(self.dist.max(initial=0))):
            on = self.dist[rows, pose] > 0
            step = next_pose[pose, self.moves[rows, pose]]
            pose = np.where(on, step, pose)
        return np.where(self.dist >= 0, pose, -1)


def two_legs(first: WalkTable, then: WalkTable, next_pose: np.ndarray) -> WalkTable:
    """The walks of ``first`` and, from where each ends, of ``then`` (``near_best``: ``near``'s
    then ``pose_model_ties``'s); -1 where either leg is unreachable."""
    ends = first.ends(next_pose)
    second = np.take_along_axis(then.dist, np.maximum(ends, 0), 1)
    ok = (ends >= 0) & (second >= 0)
    dist = np.where(ok, first.dist + second, -1).astype(np.int32)
    return WalkTable(dist, first.moves, legs=(first, then))


def candidate_poses(graph: ZoneGraph, belief: np.ndarray, m: int) -> list[np.ndarray]:
    """Each zone's ``m`` member poses of highest ``belief`` (P,), best first; ties go to the
    zone's anchor, then to the lowest pose id (the order of ``pose_model``'s walk goals, so the
    first is its goal)."""
    out = []
    for z in range(graph.n_zones):
        members = np.flatnonzero(graph.pose_zone == z)
        b = belief[members]
        order = np.lexsort((members, members != graph.anchor_pose[z], -b))
        out.append(members[order[:m]])
    return out


def belief_walks(
    graph: ZoneGraph, world: World, belief: np.ndarray, candidates: int, cost: float = NEAR_COST
) -> WalkTable:
    """The walks of ``pose_model_ties`` (``candidates`` 1) and ``near`` (``candidates``
    :data:`NEAR_CANDIDATES`) for a target whose pose probabilities are ``belief`` (P,): at every
    pose, the candidate maximising p - ``cost`` * d (integer units, the first candidate on a
    tie), reached along the shortest path of largest summed ``belief``."""
    belief = np.asarray(belief, np.float64)
    k, p = graph.n_zones, graph.n_poses
    next_pose = world.graph.next_pose
    cands = candidate_poses(graph, belief, candidates)
    every = np.concatenate(cands)
    d_all = distances_to_poses(next_pose, every, world.reverse)  # (sum M, P)
    units = np.round(belief * _UNITS).astype(np.int64)
    step = int(round(cost * _UNITS))
    dist = np.full((k, p), -1, np.int32)
    picks, rows, start = [], [], 0
    for z, c in enumerate(cands):
        d = d_all[start : start + len(c)]  # (M, P)
        reach = d >= 0
        score = np.where(
            reach, units[c][:, None] - step * d.astype(np.int64), np.iinfo(np.int64).min
        )
        pick = score.argmax(0)  # (P,) the first best candidate
        dist[z] = np.where(reach.any(0), np.take_along_axis(d, pick[None], 0)[0], -1)
        picks.append(pick + start)
        rows.append(np.unique(pick) + start)
        start += len(c)
    won = np.concatenate(rows)  # the candidates some pose walks to
    m = tie_broken_moves(next_pose, d_all[won], belief)  # (W, P)
    moves = np.stack([m[np.searchsorted(won, pk), np.arange(p)] for pk in picks])
    return WalkTable(dist, moves)


def table_key(world: World, inputs: str, walk_goal: str, target: int) -> str:
    """A digest of what one belief walk table is computed from (its disk cache's key):
    ``inputs``, the digest of the pose model's inputs
    (:func:`~loat_graph.baselines.pose_belief.pose_inputs_digest`), the pose graph, the walk
    goal's settings and the target."""
    h = hashlib.sha256(
        f"{inputs}:{walk_goal}:{target}:{NEAR_CANDIDATES}:{NEAR_COST}:v{TABLE_VERSION}".encode()
    )
    h.update(np.ascontiguousarray(world.graph.next_pose).tobytes())
    return h.hexdigest()[:16]


class SceneWalks:
    """One scene's :class:`WalkTable` for every target under ``walk_goal``, memoised per target.

    Args:
        graph: the scene's zone graph.
        world: the scene's World (its pose graph).
        walk_goal: one of :data:`WALK_GOALS`.
        goals: (K, V) each zone's walk goal for every category (``anchor``, ``pose_model``).
        belief: target index -> (P,) the pose model's probabilities (the belief walks).
        cache: keep the belief walks' tables on disk (``cache_dir()/walk_tables``), keyed by
            ``inputs`` (:func:`table_key`; needed then).
        inputs: the digest of the pose model's inputs for this scene
            (:func:`~loat_graph.baselines.pose_belief.pose_inputs_digest`).
    """

    def __init__(
        self,
        graph: ZoneGraph,
        world: World,
        walk_goal: str,
        goals: np.ndarray | None = None,
        belief: Callable[[int], np.ndarray] | None = None,
        cache: bool = True,
        inputs: str | None = None,
    ) -> None:
        if walk_goal not in WALK_GOALS:
            raise ValueError(f"walk_goal={walk_goal!r}: expected one of {', '.join(WALK_GOALS)}")
        if walk_goal in BELIEF_WALKS and belief is None:
            raise ValueError(f"walk_goal={walk_goal}: needs the pose model's probabilities")
        if walk_goal == "pose_model":
            from loat_graph.policy.zone_env import check_walk_goals

            if goals is None:
                raise ValueError("walk_goal=pose_model: needs the walk goals")
            goals = check_walk_goals(graph, goals)
        self.graph, self.world, self.walk_goal = graph, world, walk_goal
        if walk_goal in BELIEF_WALKS and cache and inputs is None:
            raise ValueError(f"walk_goal={walk_goal}: a disk cache needs the inputs' digest")
        self.goals, self.belief, self.cache, self.inputs = goals, belief, cache, inputs
        self._tables: dict[int, WalkTable] = {}

    def table(self, target: int) -> WalkTable:
        """The walks toward ``target`` (a vocabulary index)."""
        t = int(target)
        if t not in self._tables:
            self._tables[t] = self._build(t)
        return self._tables[t]

    def _build(self, t: int) -> WalkTable:
        from loat_graph.policy.zone_env import anchor_distances, goal_distances

        g, w = self.graph, self.world
        if self.walk_goal == "anchor":
            return WalkTable(anchor_distances(g, w))
        if self.walk_goal == "pose_model":
            return WalkTable(goal_distances(g, w, self.goals[:, t]))
        if self.walk_goal == "near_best":
            first, then = (self._belief_table(t, goal) for goal in ("near", "pose_model_ties"))
            if not self.cache:
                return two_legs(first, then, w.graph.next_pose)
            # The legs are near's and pose_model_ties' cached tables; their sum along the walk
            # is cached too, so a warm start does not walk every table again (ends).
            dist = self._cached(
                t, "near_best", "dist", lambda: two_legs(first, then, w.graph.next_pose).dist
            )
            return WalkTable(dist, first.moves, legs=(first, then))
        return self._belief_table(t, self.walk_goal)

    def _belief_table(self, t: int, walk_goal: str) -> WalkTable:
        """The one-leg belief walk ``walk_goal`` toward ``t``, from the disk cache if asked."""
        g, w = self.graph, self.world
        m = 1 if walk_goal == "pose_model_ties" else NEAR_CANDIDATES
        if not self.cache:
            return belief_walks(g, w, self.belief(t), m)
        memo: list[WalkTable] = []

        def build(part: str) -> np.ndarray:
            if not memo:
                memo.append(belief_walks(g, w, self.belief(t), m))
            return getattr(memo[0], part)

        return WalkTable(
            self._cached(t, walk_goal, "dist", lambda: build("dist")),
            self._cached(t, walk_goal, "moves", lambda: build("moves")),
        )

    def _cached(
        self, t: int, walk_goal: str, part: str, build: Callable[[], np.ndarray]
    ) -> np.ndarray:
        """One (K, P) array of ``walk_goal``'s table toward ``t`` (``part``: ``dist``, int32, or
        ``moves``, int8) from the disk cache, built and written by ``build`` when missing or
        damaged (:func:`table_key`)."""
        from loat_graph.io import cached_array
        from loat_graph.paths import cache_dir

        g, w = self.graph, self.world
        key = table_key(w, self.inputs, walk_goal, t)
        path = cache_dir() / "walk_tables" / f"{g.scene}-{w.vocab[t]}-{key}.{part}.npz"
        dtype = np.int32 if part == "dist" else np.int8
        return cached_array(
            path, build, (g.n_zones, g.n_poses), dtype, "walk-table", key=part, checksum=True
        )
