"""The zone-level environment batched over N episodes in numpy: the rules of
:class:`~loat_graph.policy.zone_env.ZoneNavEnv` (anchor walks, local searches, exhausted zones,
first sight and Done, step limits, the online HOZ update) applied to N episodes in lockstep.

Every scene's tables are concatenated once (:class:`ZoneTables`): the pose graph, the visibility
table, each zone's anchor distances and, for local searches, the distance from every pose to
every cell, and the controller's next move toward every walk goal. A walk's moves do not depend
on what it sees, so a decision first finds the poses of all N walks, one column per action (a
walk to a goal pose takes exactly its distance in next-move look-ups; a search steps greedily on
the cell distances, then turns a full circle); first sight along those poses (rows of the
visibility table, or the noise model's reports) decides where each walk stops, and the episodes
then take those actions in order: the same state, float for float, as stepping every episode
action by action. ``tests/policy/
test_vec_zone_env.py`` checks that it reproduces ``ZoneNavEnv`` decision for decision (poses,
steps, rewards, features, masks) on random zone choices.

Rewards (SAVN's, as ``GridNavEnv``): -0.01 per low-level action, +5 for the successful Done.
A decision that took k actions returns their sum (``reward``), its k (``steps``) and, for
semi-MDP credit, the rewards discounted inside the decision, sum_j gamma^j r_j
(``discounted_reward``, with ``step_gamma``); the learner then discounts the next decision by
gamma^k.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from loat_graph.io import array_digest, cached_array
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.model import ZoneBatch
from loat_graph.policy.walks import BELIEF_WALKS
from loat_graph.policy.zone_env import anchor_distances, check_walk_goals, pose_distances
from loat_graph.sim.detector import DetectionTable, detection_table, noisy_detections
from loat_graph.sim.env import STEP_PENALTY, SUCCESS_REWARD
from loat_graph.sim.grid import POSES_PER_CELL, Action
from loat_graph.sim.paths import distance_to_goals
from loat_graph.sim.world import World

#: Distance stored for "unreachable" in the int16 tables (larger than any real walk).
FAR = np.int16(32000)
N_MOVES = int(Action.DONE)  # MoveAhead, RotateLeft, RotateRight, LookUp, LookDown
_CELL_DIST: dict[str, np.ndarray] = {}


CELL_DIST_VERSION = 2


def far_int16(dist: np.ndarray) -> np.ndarray:
    """``dist`` (any shape; -1 where unreachable) as the tables' int16: FAR where unreachable or
    farther."""
    return np.clip(np.where(dist < 0, FAR, dist), 0, FAR).astype(np.int16)


def greedy_moves(dist: np.ndarray, next_local: np.ndarray) -> np.ndarray:
    """(..., P) int8 the controller's move at every pose toward the goal of each distance row
    ``dist`` (..., P) (int16, FAR where unreachable): the first move (in SAVN's action order,
    as ``GridController``'s ``greedy_action``) whose next pose is one action closer; 0 where
    none is (at the goal, or unreachable). ``next_local`` (P, 5): the scene's moves, local ids."""
    d = np.asarray(dist)
    closer = d[..., next_local] == (d[..., None] - 1)  # (..., P, 5)
    return closer.argmax(-1).astype(np.int8)


def cell_distances(world: World) -> np.ndarray:
    """(C, P) int16 actions (no Done) from every pose to the nearest pose of each cell; FAR
    where unreachable. Memoised per process, and on disk in the cache folder keyed by a digest
    of the pose graph; the file carries a sha256 of the table, and a stale, damaged or
    unreadable file is rebuilt with one warning."""
    from loat_graph.paths import cache_dir

    g = world.graph
    key = array_digest(g.next_pose)[:16]
    name = f"{world.scene.name}-{key}-v{CELL_DIST_VERSION}"
    if name in _CELL_DIST:
        return _CELL_DIST[name]

    def build() -> np.ndarray:
        out = np.empty((g.n_cells, g.n_poses), np.int16)
        goal = np.zeros(g.n_poses, bool)
        for c in range(g.n_cells):
            goal[:] = False
            goal[c * POSES_PER_CELL : (c + 1) * POSES_PER_CELL] = True
            d = distance_to_goals(g.next_pose, goal, count_done=False, reverse=world.reverse)
            out[c] = np.where(d < 0, FAR, d)
        return out

    out = cached_array(
        cache_dir() / "cell_dist" / f"{name}.npz",
        build,
        (g.n_cells, g.n_poses),
        np.int16,
        "cell-distance",
        key="dist",
        checksum=True,
    )
    _CELL_DIST[name] = out
    return out


def variant_key(scene: str, j: int) -> str:
    """The ``ZoneTables`` key of ``scene`` mapped by its j-th variant zone graph (j >= 1)."""
    return f"{scene}@{j}"


class ZoneTables:
    """Every scene's zone-level tables, concatenated (global pose ids ``offset[s] + p``).

    Shapes (S scenes, P poses in all, K zones, V categories, U the most cells of a zone):
        next_pose (P, 5) int64 global; vis (P, V) bool; pose_zone (P,) int64; pose_cell (P,)
        int64 local cell id; anchor_dist (P, K) int16 (to the anchors of the pose's scene);
        zone_cells (S, K, U) int64 local cell ids, -1 padded; features0, prior (S, K, V) float32;
        proximity (S, K, K) float32; located (S, K, V) bool (``ZoneGraph.full_features > 0``, a
        training label only); detections (P, V) uint16 report probabilities of the noise
        model (:class:`~loat_graph.sim.detector.DetectionTable`), None for the exact detector.

    The detector is the worlds' (``World.detector``): every scene must have the same noise model
    (``noise``, None for the exact detector). The legacy per-call ``miss_prob`` and
    ``false_positive_prob`` draw from a per-episode random stream at every call and cannot be
    batched; they are refused.

    ``variants``: more zone graphs of the same rooms (the ``zone_variants`` augmentation), each
    a ``SceneGraphs`` of the same number of zones; variant j of the scenes in
    ``variant_scenes`` (default: every world) is one more table row, keyed
    :func:`variant_key` (scene, j), for ``VecZoneEnv.reset_one``.

    ``walk_goal``: where a walk to a zone ends (``loat_graph.policy.walks.WALK_GOALS``).
    ``anchor`` (default): ``anchor_dist`` above. Otherwise each (scene, target, zone) has its own
    walk goal (``SceneGraphs.walk_goals``), and the distances to them are rows of
    ``goal_flat`` (int16, the distinct goal poses of each scene, one row of that scene's poses
    each) starting at ``goal_rows`` (S, V, K) int64; :meth:`goal_dist` reads either.
    ``anchor_move`` (P, K) int8 and ``goal_move`` (as ``goal_flat``) hold the controller's next
    move toward each walk goal (:func:`greedy_moves`), so a walk's step is one look-up
    (:meth:`walk_rows`). The walks that read the target's pose probabilities
    (``pose_model_ties``, ``near``, ``near_best``: :class:`~loat_graph.policy.walks.WalkTable`)
    have one row of distances and one of moves per (scene, target, zone) (``near_best``: the
    walks' distances and each of its two legs' distances and moves, ``goal_legs``), for the
    ``targets`` each scene shows (None: every category it shows); ``goal_rows`` is -1 for the
    others, and an episode with such a target is refused (:meth:`VecZoneEnv.reset_one`).
    """

    def __init__(
        self,
        worlds: Sequence[World],
        graphs: SceneGraphs,
        with_cell_dist: bool = True,
        variants: Sequence[SceneGraphs] = (),
        variant_scenes: Collection[str] | None = None,
        walk_goal: str = "anchor",
        targets: Collection[str] | None = None,
    ) -> None:
        self.walk_goal = walk_goal
        self.worlds = list(worlds)
        self.names = [w.scene.name for w in self.worlds]
        gs = [graphs.get(n) for n in self.names]
        mapped = [w for w in worlds if variant_scenes is None or w.scene.name in variant_scenes]
        sources = [graphs] * len(self.worlds)  # the SceneGraphs of each table row
        for j, more in enumerate(variants, 1):
            self.worlds += mapped
            self.names += [variant_key(w.scene.name, j) for w in mapped]
            gs += [more.get(w.scene.name) for w in mapped]
            sources += [more] * len(mapped)
        self.index = {n: i for i, n in enumerate(self.names)}
        ks = {g.n_zones for g, _ in gs}
        if len(ks) != 1:
            raise ValueError(f"ZoneTables: every scene needs the same number of zones, got {ks}")
        self.k = k = ks.pop()
        self.vocab = self.worlds[0].vocab
        self.v = len(self.vocab)
        legacy = [
            w.scene.name
            for w in self.worlds
            if w.detector.miss_prob or w.detector.false_positive_prob
        ]
        if legacy:
            raise ValueError(
                f"ZoneTables: {legacy[0]} has the legacy detector noise (miss_prob, "
                "false_positive_prob), which draws per call and cannot be batched; use the "
                "noise model (detector=realistic or detector.noise=...)"
            )
        noises = {w.detector.noise for w in self.worlds}
        if len(noises) != 1:
            raise ValueError(
                "ZoneTables: the scenes' worlds have different detector noise models; load "
                "them with the same DetectorConfig"
            )
        self.noise = noises.pop()
        n_poses = np.array([w.graph.n_poses for w in self.worlds])
        self.n_poses = n_poses
        self.offset = np.concatenate([[0], np.cumsum(n_poses)[:-1]]).astype(np.int64)
        self.next_pose = np.concatenate(
            [
                w.graph.next_pose[:, :N_MOVES] + o
                for w, o in zip(self.worlds, self.offset, strict=True)
            ]
        ).astype(np.int64)
        self.vis = np.concatenate([w.visibility.categories for w in self.worlds])
        self.pose_zone = np.concatenate([g.pose_zone for g, _ in gs]).astype(np.int64)
        self.pose_cell = np.concatenate([np.arange(p) // POSES_PER_CELL for p in n_poses])
        self.anchor_dist = np.concatenate(
            [far_int16(anchor_distances(g, w)).T for (g, _), w in zip(gs, self.worlds, strict=True)]
        )
        # The controller's next move toward each anchor, (P, K): a walk's step is one look-up.
        self.anchor_move = np.concatenate(
            [
                greedy_moves(
                    self.anchor_dist[o : o + w.graph.n_poses].T, w.graph.next_pose[:, :N_MOVES]
                ).T
                for w, o in zip(self.worlds, self.offset, strict=True)
            ]
        )
        cells = [[np.unique(g.members(z) // POSES_PER_CELL) for z in range(k)] for g, _ in gs]
        u = max(len(c) for zs in cells for c in zs)
        self.zone_cells = np.full((len(gs), k, u), -1, np.int64)
        for s, zs in enumerate(cells):
            for z, c in enumerate(zs):
                self.zone_cells[s, z, : len(c)] = c
        self.n_cells = np.array([w.graph.n_cells for w in self.worlds])
        self.features0 = np.stack([g.features for g, _ in gs]).astype(np.float32)
        self.prior = np.stack([p for _, p in gs]).astype(np.float32)
        self.proximity = np.stack([g.proximity for g, _ in gs]).astype(np.float32)
        # Ground truth: some pose of zone k sees category v; the auxiliary loss's label
        # (``algo.aux_coef``), never a policy input.
        self.located = np.stack([g.full_features > 0 for g, _ in gs])
        self.max_steps = np.array([w.max_steps for w in self.worlds])
        self.detections: DetectionTable | None = None
        if self.noise is not None:
            self.detections = DetectionTable.concatenate(
                [detection_table(w, self.noise) for w in self.worlds]
            )
        self.goal_rows: np.ndarray | None = None
        if walk_goal in BELIEF_WALKS:
            self._belief_tables(gs, sources, walk_goal, targets)
        elif walk_goal != "anchor":
            self._goal_tables(gs, sources, walk_goal)
        self.cell_dist = None
        if with_cell_dist:
            blocks = [cell_distances(w).reshape(-1) for w in self.worlds]
            self.cd_base = np.concatenate([[0], np.cumsum([len(b) for b in blocks])[:-1]])
            self.cell_dist = np.concatenate(blocks)

    def _goal_tables(self, gs: list, sources: list[SceneGraphs], walk_goal: str) -> None:
        """``goal_flat`` and ``goal_rows`` of the per-target walk goals (class docstring)."""
        blocks, moves, base = [], [], 0
        self.goal_rows = np.empty((len(gs), self.k, self.v), np.int64)
        for s, ((g, _), w, src) in enumerate(zip(gs, self.worlds, sources, strict=True)):
            goals = check_walk_goals(g, src.walk_goals(w.scene.name, walk_goal))  # (K, V)
            poses, inverse = np.unique(goals, return_inverse=True)
            d = np.stack([pose_distances(g, w, q) for q in poses])  # (G, P_s)
            d = far_int16(d)
            blocks.append(d.reshape(-1))
            moves.append(greedy_moves(d, w.graph.next_pose[:, :N_MOVES]).reshape(-1))
            self.goal_rows[s] = base + inverse.reshape(goals.shape) * g.n_poses
            base += d.size
        self.goal_rows = np.ascontiguousarray(self.goal_rows.transpose(0, 2, 1))  # (S, V, K)
        self.goal_flat = np.concatenate(blocks)
        self.goal_move = np.concatenate(moves)  # the controller's next move, as goal_flat
        self.goal_legs = [(self.goal_flat, self.goal_move)]

    def _belief_tables(
        self, gs: list, sources: list[SceneGraphs], walk_goal: str, targets: Collection[str] | None
    ) -> None:
        """``goal_flat``, ``goal_move`` and ``goal_rows`` of the belief walks: one row per
        (scene, target, zone) (class docstring)."""
        wanted = np.ones(self.v, bool)
        if targets is not None:
            unknown = sorted(set(targets) - set(self.vocab))
            if unknown:
                raise ValueError(f"ZoneTables: targets {unknown[:3]} are not in the vocabulary")
            wanted = np.isin(np.array(self.vocab), list(targets))

        # parts: the walks' distances, then each leg's distances and moves (one leg: its
        # distances are the walks').
        two = walk_goal == "near_best"
        parts: list[list[np.ndarray]] = [[] for _ in range(5 if two else 2)]
        base = 0
        self.goal_rows = np.full((len(gs), self.v, self.k), -1, np.int64)
        for s, ((g, _), w, src) in enumerate(zip(gs, self.worlds, sources, strict=True)):
            walks = src.scene_walks(w.scene.name, walk_goal)
            if walks.graph is not g:
                raise ValueError(f"ZoneTables: {w.scene.name}'s walks are of another zone graph")
            for t in np.flatnonzero(wanted & w.visibility.categories.any(0)):
                table = walks.table(int(t))
                got = [far_int16(table.dist).reshape(-1)]
                if two:
                    for leg in table.legs:
                        got += [far_int16(leg.dist).reshape(-1), leg.moves.reshape(-1)]
                else:
                    got.append(table.moves.reshape(-1))
                for part, a in zip(parts, got, strict=True):
                    part.append(a)
                self.goal_rows[s, t] = base + np.arange(self.k) * g.n_poses
                base += table.dist.size
        types = [np.int16, np.int16, np.int8, np.int16, np.int8] if two else [np.int16, np.int8]
        flat = [np.concatenate(p or [np.zeros(0, d)]) for p, d in zip(parts, types, strict=True)]
        self.goal_flat = flat[0]
        # Each leg's (distances, moves) in walk order, as goal_flat (walk_rows).
        self.goal_legs = [(flat[1], flat[2]), (flat[3], flat[4])] if two else [(flat[0], flat[1])]
        self.goal_move = self.goal_legs[0][1]

    def goal_dist(
        self, scene: np.ndarray, target: np.ndarray, pose: np.ndarray, zone: np.ndarray | None
    ) -> np.ndarray:
        """Actions (int16) from global poses ``pose`` (n,) to the walk goals of episodes in
        table rows ``scene`` (n,) with targets ``target`` (n,): to every zone's, (n, K), when
        ``zone`` is None; else to zone ``zone`` (n,)'s, (n,) (:meth:`walk_rows`)."""
        if zone is not None:
            dist, _, base, stride = self.walk_rows(scene, target, zone)
            return dist[base + pose * stride]
        if self.goal_rows is None:
            return self.anchor_dist[pose]
        rows = self.goal_rows[scene, target]  # (n, K)
        return self.goal_flat[rows + (pose - self.offset[scene])[:, None]]

    def walk_rows(
        self, scene: np.ndarray, target: np.ndarray, zone: np.ndarray
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], np.ndarray, int]:
        """Where the walks of episodes in table rows ``scene`` (n,) with targets ``target`` (n,)
        toward zone ``zone`` (n,)'s walk goal read their tables: (distances, legs, base (n,),
        stride), a global pose ``p``'s entries being ``distances[base + p * stride]`` (the
        same values as :meth:`goal_dist`) and, for each leg's (distances, moves) in walk
        order, ``moves[base + p * stride]`` (one leg but for ``near_best``)."""
        if self.goal_rows is None:
            dist = self.anchor_dist.reshape(-1)
            return dist, [(dist, self.anchor_move.reshape(-1))], zone, self.k
        start = self.goal_rows[scene, target, zone]
        return self.goal_flat, self.goal_legs, start - self.offset[scene], 1


@dataclass
class VecStep:
    """What one batched decision returns (arrays over the N episodes)."""

    reward: np.ndarray  # (N,) summed step rewards of the decision
    discounted_reward: np.ndarray  # (N,) sum_j step_gamma^j r_j
    steps: np.ndarray  # (N,) low-level actions the decision took
    done: np.ndarray  # (N,) the episode ended (Done or step limit)
    success: np.ndarray  # (N,)


class VecZoneEnv:
    """N zone-level episodes stepped together (see the module docstring).

    Args:
        tables: the scenes' tables.
        n: number of episodes N.
        alpha: HOZ's online update rate (as ``OnlineZoneGraph``).
        step_gamma: discount per low-level action for ``discounted_reward``.
        seed: seeds the episode seeds that :meth:`reset_one` draws when it is given none (they
            key the detector noise; unused by the exact detector).
    """

    def __init__(
        self,
        tables: ZoneTables,
        n: int,
        alpha: float = 0.5,
        step_gamma: float = 0.99,
        seed: int = 0,
    ) -> None:
        if tables.cell_dist is None:
            raise ValueError("VecZoneEnv needs ZoneTables(with_cell_dist=True) for local searches")
        self.t, self.n, self.alpha, self.step_gamma = tables, n, float(alpha), float(step_gamma)
        k, v = tables.k, tables.v
        self.scene = np.zeros(n, np.int64)
        self.pose = np.zeros(n, np.int64)  # global pose id
        self.target = np.zeros(n, np.int64)
        self.steps = np.zeros(n, np.int64)
        self.max_steps = np.ones(n, np.int64)
        self.shortest = np.ones(n, np.int64)
        self.done = np.ones(n, bool)
        self.success = np.zeros(n, bool)
        self.called_done = np.zeros(n, bool)  # Done was issued (a failed one is a false Done)
        self.ep_seed = np.zeros(n, np.int64)  # keys the detector noise (GridNavEnv's seed)
        self._rng = np.random.default_rng(seed)
        self.feats = np.zeros((n, k, v), np.float32)
        self.seen = np.zeros((n, v), bool)
        self.visited = np.zeros((n, k), bool)
        self.chosen = np.zeros((n, k), np.float32)
        self.visited_cells = np.zeros((n, int(tables.n_cells.max())), bool)

    # -- episodes --------------------------------------------------------------------------
    def reset_one(
        self,
        i: int,
        scene: str,
        target: str,
        start_pose_id: int,
        shortest_path: int,
        max_steps: int | None = None,
        seed: int | None = None,
        hide: np.ndarray | None = None,
        observe: bool = True,
    ) -> None:
        """Start episode ``i``: ``target`` in ``scene`` from local pose ``start_pose_id``.

        ``seed``: the episode seed that keys the detector noise, as ``GridNavEnv(seed=...)``
        (``loat-eval`` uses ``episode_seed(seed, episode id)``); None draws one from the env's
        own stream. ``hide``: (V,) bool categories the map prior does not record in this
        episode (training augmentation, ``map_dropout``); the detector still sees them.
        ``observe=False`` leaves the start pose's observation to :meth:`observe_started`, so
        that many episodes started together observe in one batched call (the same state: an
        episode's observation touches its own rows only)."""
        t = self.t
        drawn = int(self._rng.integers(2**31))  # drawn always: the stream does not depend on seed
        self.ep_seed[i] = drawn if seed is None else int(seed)
        s = t.index[scene]
        ti = t.vocab.index(target)
        if t.goal_rows is not None and t.goal_rows[s, ti, 0] < 0:
            raise ValueError(
                f"VecZoneEnv: no walk_goal={t.walk_goal} tables for {target} in {scene} (the "
                "tables hold the targets ZoneTables(targets=...) named that the scene shows)"
            )
        self.scene[i], self.target[i] = s, ti
        self.pose[i] = t.offset[s] + start_pose_id
        self.steps[i], self.done[i], self.success[i] = 0, False, False
        self.called_done[i] = False
        self.max_steps[i] = max_steps or t.max_steps[s]
        self.shortest[i] = shortest_path
        self.feats[i] = t.features0[s]
        if hide is not None:
            self.feats[i][:, hide] = 0.0
        self.seen[i] = False
        self.visited[i] = False
        self.chosen[i] = 0.0
        self.visited_cells[i] = False
        if observe:
            self._observe(np.array([i]))

    def observe_started(self, idx: np.ndarray) -> None:
        """The start observation of episodes ``idx``, started by ``reset_one(observe=False)``."""
        self._observe(np.asarray(idx, np.int64))

    def detect(self, idx: np.ndarray) -> np.ndarray:
        """(n, V) bool what the detector reports at the current pose of episodes ``idx``: the
        visibility table, or the noise model's reports keyed by (episode seed, local pose id)."""
        return self._detect_at(self.pose[idx], self.scene[idx], self.ep_seed[idx])

    def _detect_at(self, p: np.ndarray, scene: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """(n, V) bool the reports at global poses ``p`` (n,) in episodes of table rows
        ``scene`` and seeds ``seed`` (:meth:`detect`)."""
        t = self.t
        if t.detections is None:
            return t.vis[p]
        return noisy_detections(t.detections, p - t.offset[scene], seed, p)

    def _observe(self, idx: np.ndarray) -> np.ndarray:
        """Online update at the current pose of episodes ``idx``; returns their detections."""
        det = self.detect(idx)  # (n, V)
        self._record(idx, self.pose[idx], det)
        return det

    def _record(self, idx: np.ndarray, p: np.ndarray, det: np.ndarray) -> None:
        """What episodes ``idx`` (n,), each once, note at global poses ``p`` (n,) where they
        detect ``det`` (n, V): the pose's cell reached, HOZ's online update of the pose's zone
        (``OnlineZoneGraph``), the categories seen."""
        t = self.t
        self.visited_cells[idx, t.pose_cell[p]] = True
        z = t.pose_zone[p]
        a = self.alpha
        self.feats[idx, z] = a * det + (1.0 - a) * self.feats[idx, z]
        self.seen[idx] |= det

    # -- observations ----------------------------------------------------------------------
    def located(self) -> np.ndarray:
        """(N, K) bool: which zones of each episode's scene see its target (ground truth,
        :attr:`ZoneTables.located`; a training label, not an observation)."""
        return self.t.located[self.scene, :, self.target]

    def _cells_reached(self, idx: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(n, K) int: each zone's cells reached in the episode and its number of cells."""
        idx = np.arange(self.n) if idx is None else idx
        zc = self.t.zone_cells[self.scene[idx]]  # (n, K, U), -1 padded
        vc = np.take_along_axis(
            self.visited_cells[idx], np.maximum(zc, 0).reshape(len(idx), -1), 1
        ).reshape(zc.shape)
        return (vc & (zc >= 0)).sum(-1), (zc >= 0).sum(-1)

    @staticmethod
    def _coverage(reached: np.ndarray, cells: np.ndarray) -> np.ndarray:
        return np.where(cells > 0, reached / np.maximum(cells, 1), 1.0).astype(np.float32)

    def coverage(self, idx: np.ndarray | None = None) -> np.ndarray:
        """(n, K) float32 share of each zone's cells reached (``ZoneRules.coverage``)."""
        return self._coverage(*self._cells_reached(idx))

    def exhausted(self, idx: np.ndarray | None = None) -> np.ndarray:
        """(n, K) zones whose every cell was reached in the episode."""
        reached, cells = self._cells_reached(idx)
        return reached == cells

    def valid(
        self, idx: np.ndarray | None = None, exhausted: np.ndarray | None = None
    ) -> np.ndarray:
        """(n, K) zones that may be chosen (ZoneNavEnv's rule: not an exhausted zone whose
        anchor the agent stands at; everything when that leaves none). ``exhausted``: the
        episodes' :meth:`exhausted`, when the caller has it already."""
        idx = np.arange(self.n) if idx is None else idx
        dist = self.t.goal_dist(self.scene[idx], self.target[idx], self.pose[idx], None)  # (n, K)
        exhausted = self.exhausted(idx) if exhausted is None else exhausted
        valid = ~(exhausted & (dist == 0))
        valid[~valid.any(1)] = True
        return valid

    def searches(self, zones: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """(n,) bool whether choosing ``zones`` (n,) in episodes ``idx`` is a local search or a
        turn in the zone (``ZoneRules.plan``): at the zone's anchor, or inside a zone chosen
        before; otherwise it is a walk to the anchor."""
        idx = np.arange(self.n) if idx is None else idx
        here = self.pose[idx]
        at_anchor = self.t.goal_dist(self.scene[idx], self.target[idx], here, zones) == 0
        return at_anchor | (self.visited[idx, zones] & (self.t.pose_zone[here] == zones))

    def batch(self) -> ZoneBatch:
        """The policy inputs of all N episodes (what ``zone_batch`` gives for each)."""
        t, n = self.t, self.n
        ar = np.arange(n)
        zone = t.pose_zone[self.pose]
        in_zone = np.zeros((n, t.k), np.float32)
        in_zone[ar, zone] = 1.0
        dist = t.goal_dist(self.scene, self.target, self.pose, None).astype(np.float32) / 100.0
        prior_t = t.prior[self.scene, :, self.target]  # (n, K)
        feat_t = self.feats[ar, :, self.target]  # (n, K)
        reached, cells = self._cells_reached(None)  # once for the memory and the mask
        memory = [self._coverage(reached, cells), self.chosen / 5.0]  # N_MEMORY (zone_memory)
        scalars = np.stack(
            [in_zone, self.visited.astype(np.float32), dist, prior_t, feat_t, *memory], -1
        )
        context = np.stack(
            [self.steps / self.max_steps, self.visited.mean(1), self.seen.mean(1)], -1
        ).astype(np.float32)
        present = (self.feats > 0).any(1) | self.seen
        return ZoneBatch(
            features=torch.from_numpy(self.feats.copy()),
            present=torch.from_numpy(present),
            scalars=torch.from_numpy(scalars.astype(np.float32)),
            adjacency=torch.from_numpy(t.proximity[self.scene]),
            valid=torch.from_numpy(self.valid(exhausted=reached == cells)),
            target=torch.from_numpy(self.target.copy()),
            context=torch.from_numpy(context),
        )

    # -- one decision ----------------------------------------------------------------------
    def step(self, zones: np.ndarray, active: np.ndarray | None = None) -> VecStep:
        """Every active, unfinished episode walks to (or searches) its zone in ``zones`` (N,)."""
        t, n = self.t, self.n
        zones = np.asarray(zones, np.int64)
        if zones.shape != (n,) or (zones < 0).any() or (zones >= t.k).any():
            raise ValueError(f"VecZoneEnv.step: zones must be (N,) = ({n},) in [0, {t.k})")
        act = ~self.done if active is None else (np.asarray(active, bool) & ~self.done)
        reward = np.zeros(n, np.float64)
        disc = np.zeros(n, np.float64)
        steps0 = self.steps.copy()
        idx = np.flatnonzero(act)
        z = zones[idx]
        search = self.searches(z, idx)
        # Local searches: the goal is the zone's cells not reached yet at the decision's start.
        zc = t.zone_cells[self.scene[idx], z]  # (n, U)
        unvisited = (zc >= 0) & ~np.take_along_axis(self.visited_cells[idx], np.maximum(zc, 0), 1)
        walks = ~search | unvisited.any(1)
        w_idx = idx[walks]
        self._walk(w_idx, z[walks], search[walks], zc[walks], unvisited[walks], reward, disc)
        # Nothing left to do there (a search of a fully reached zone): it still costs a step.
        idle = act & (self.steps == steps0) & ~self.done
        if idle.any():
            j = np.flatnonzero(idle)
            self._apply(j, np.full(len(j), int(Action.ROTATE_RIGHT)), steps0, reward, disc)
            j = j[~self.done[j]]
            det = self._observe(j)
            self._done_if_seen(j, det, steps0, reward, disc)
        self.visited[idx, z] = True
        self.chosen[idx, z] += 1
        return VecStep(reward, disc, self.steps - steps0, self.done & act, self.success & act)

    def _apply(
        self,
        j: np.ndarray,
        actions: np.ndarray,
        steps0: np.ndarray,
        reward: np.ndarray,
        disc: np.ndarray,
    ) -> None:
        """One low-level action for episodes ``j`` (GridNavEnv.step_raw's rules)."""
        is_done = actions == int(Action.DONE)
        gj = self.step_gamma ** (self.steps[j] - steps0[j])
        moving = j[~is_done]
        self.pose[moving] = self.t.next_pose[self.pose[moving], actions[~is_done]]
        self.steps[j] += 1
        r = np.full(len(j), STEP_PENALTY)
        if is_done.any():
            dj = j[is_done]
            ok = self.t.vis[self.pose[dj], self.target[dj]]
            self.success[dj] = ok
            self.done[dj] = self.called_done[dj] = True
            r[is_done] = np.where(ok, SUCCESS_REWARD, STEP_PENALTY)
        self.done[moving] |= self.steps[moving] >= self.max_steps[moving]
        reward[j] += r
        disc[j] += gj * r

    def _done_if_seen(
        self,
        j: np.ndarray,
        det: np.ndarray,
        steps0: np.ndarray,
        reward: np.ndarray,
        disc: np.ndarray,
    ) -> np.ndarray:
        """Issue Done for the episodes of ``j`` whose detections hold the target; returns the
        mask of those that did."""
        seen = det[np.arange(len(j)), self.target[j]]
        if seen.any():
            self._apply(j[seen], np.full(int(seen.sum()), int(Action.DONE)), steps0, reward, disc)
        return seen

    def _walk(
        self,
        idx: np.ndarray,
        zones: np.ndarray,
        search: np.ndarray,
        cells: np.ndarray,
        goal: np.ndarray,
        reward: np.ndarray,
        disc: np.ndarray,
    ) -> None:
        """The controller's walks of episodes ``idx``: anchor walks (greedy on the anchor's
        distance table) and searches (greedy on the distance to the nearest goal cell, then a
        full circle of RotateRight), watching for the target at every pose.

        A walk's moves do not depend on what it sees, so the poses of all walks are found first,
        one column per action (:meth:`_walk_poses`); what the walks see there decides where each
        stops (first sight, then Done, or the step limit), and the episodes' state then takes
        those actions in order: the same state, float for float, as stepping action by action
        with a check at every pose (``GridController.go_to``)."""
        if len(idx) == 0:
            return
        steps0 = self.steps.copy()
        # GridController's first check: the target reported where the walk starts.
        live = ~self._done_if_seen(idx, self.detect(idx), steps0, reward, disc)
        idx, zones, search = idx[live], zones[live], search[live]
        if len(idx) == 0:
            return
        path = self._walk_poses(idx, zones, search, cells[live], goal[live])  # (n, L), -1 after
        n, length = path.shape
        left = self.max_steps[idx] - self.steps[idx]  # >= 1: the walkers are not done
        # Action l (1-based) is taken within the step limit; the pose it reaches is checked
        # unless that action used up the episode's steps.
        col = np.arange(1, length + 1)
        within = (path >= 0) & (col <= left[:, None])
        ri, ci = np.nonzero(within & (col < left[:, None]))  # the checkable poses, walk order
        j = idx[ri]
        det = self._detect_at(path[ri, ci], self.scene[j], self.ep_seed[j])  # (m, V)
        hit = np.flatnonzero(det[np.arange(len(ri)), self.target[j]])
        first = np.full(n, length + 1)  # the action whose pose sees the target, 1-based
        rows, at = np.unique(ri[hit], return_index=True)
        first[rows] = ci[hit[at]] + 1
        n_taken = (within & (col <= first[:, None])).sum(1)  # the actions each walk takes
        # The step penalties, added one action at a time as GridNavEnv.step_raw does (the walks
        # start the decision, so their reward and discounted reward start at 0).
        pen = np.full(length, STEP_PENALTY)
        reward[idx] += np.cumsum(np.concatenate([[0.0], pen]))[n_taken]
        gam = self.step_gamma ** np.arange(length)
        disc[idx] += np.cumsum(np.concatenate([[0.0], gam * pen]))[n_taken]
        # The poses checked are those up to first sight, recorded action by action (HOZ's
        # online update is sequential within a zone row).
        keep = ci < first[ri]
        ri, ci, det = ri[keep], ci[keep], det[keep]
        order = np.argsort(ci, kind="stable")
        bounds = np.concatenate([[0], np.cumsum(np.bincount(ci, minlength=length))])
        for step in range(length):
            sel = order[bounds[step] : bounds[step + 1]]
            if len(sel):
                self._record(idx[ri[sel]], path[ri[sel], step], det[sel])
        moved = n_taken > 0
        self.pose[idx[moved]] = path[np.flatnonzero(moved), n_taken[moved] - 1]
        self.steps[idx] += n_taken
        self.done[idx] |= self.steps[idx] >= self.max_steps[idx]
        stop = (first <= n_taken) & ~self.done[idx]  # saw the target at its last action
        if stop.any():
            j = idx[stop]
            self._apply(j, np.full(len(j), int(Action.DONE)), steps0, reward, disc)

    def _walk_poses(
        self,
        idx: np.ndarray,
        zones: np.ndarray,
        search: np.ndarray,
        cells: np.ndarray,
        goal: np.ndarray,
    ) -> np.ndarray:
        """(n, L) the global pose after each action of the walks of episodes ``idx`` (-1 once a
        walk has ended), whatever they see, for at most the actions the episodes have left: the
        greedy moves toward the zone's walk goal (``walk_rows``), or, for a search, toward the
        nearest of its ``goal`` (n, U) cells, then 8 RotateRight."""
        t = self.t
        n = len(idx)
        horizon = int((self.max_steps[idx] - self.steps[idx]).max())
        out = np.full((n, horizon), -1, np.int64)
        walk = np.flatnonzero(~search)
        if len(walk):
            # Every greedy move is one action closer, so a walk to a goal pose takes exactly
            # its distance in moves (FAR where unreachable: MoveAhead to the step limit).
            # A walk in two legs (near_best) takes the second leg's from where the first ends.
            j = idx[walk]
            _, legs, base, stride = t.walk_rows(self.scene[j], self.target[j], zones[walk])
            pose = self.pose[j].copy()
            col = np.zeros(len(j), np.int64)  # the actions taken so far
            for dist, move in legs:
                left = np.minimum(dist[base + pose * stride], horizon - col).astype(np.int64)
                for step in range(int(left.max(initial=0))):
                    on = np.flatnonzero(left > step)
                    p = pose[on]
                    pose[on] = t.next_pose[p, move[base[on] + p * stride]]
                    out[walk[on], col[on] + step] = pose[on]
                col += left
        found = np.flatnonzero(search)
        if len(found):
            out[found] = self._search_poses(idx[found], cells[found], goal[found], horizon)
        used = np.flatnonzero((out >= 0).any(0))
        return out[:, : used[-1] + 1 if len(used) else 0]

    def _search_poses(
        self, idx: np.ndarray, cells: np.ndarray, goal: np.ndarray, horizon: int
    ) -> np.ndarray:
        """(n, horizon) :meth:`_walk_poses` of local searches: greedy on the distance to the
        nearest of the ``goal`` (n, U) cells ``cells`` (``cell_dist``), then 8 RotateRight."""
        t = self.t
        n = len(idx)
        out = np.full((n, horizon), -1, np.int64)
        pose = self.pose[idx].copy()
        rot_left = np.full(n, 8)
        arrived = np.zeros(n, bool)
        live = np.ones(n, bool)
        base = t.cd_base[self.scene[idx]]
        width = t.n_poses[self.scene[idx]]
        off = t.offset[self.scene[idx]]
        rows_all = base[:, None] + np.where(goal, cells, 0) * width[:, None]  # (n, U)
        for step in range(horizon):
            li = np.flatnonzero(live)
            if not len(li):
                break
            p, g, rows = pose[li], goal[li], rows_all[li]
            d_here = np.where(g, t.cell_dist[rows + (p - off[li])[:, None]], FAR).min(1)
            loc_next = t.next_pose[p] - off[li][:, None]  # (m, 5)
            dn = t.cell_dist[rows[:, None, :] + loc_next[:, :, None]]  # (m, 5, U)
            first = (np.where(g[:, None, :], dn, FAR).min(2) == (d_here[:, None] - 1)).argmax(1)
            moving = (d_here > 0) & ~arrived[li]
            arrived[li[~moving]] = True
            turning = ~moving & (rot_left[li] > 0)
            go = moving | turning
            live[li[~go]] = False
            if not go.any():
                break
            actions = np.where(moving, first, int(Action.ROTATE_RIGHT))
            rot_left[li[turning]] -= 1
            gl = li[go]
            pose[gl] = t.next_pose[p[go], actions[go]]
            out[gl, step] = pose[gl]
        return out


@torch.no_grad()
def evaluate_vec(
    policy: torch.nn.Module,
    tables: ZoneTables,
    episodes: Sequence,
    n: int = 128,
    seed: int = 0,
    generator: torch.Generator | None = None,
    on_decision: Callable[..., None] | None = None,
) -> list:
    """Greedy (argmax) outcomes of a zone policy on fixed episodes (``EpisodeSpec``), ``n`` at a
    time: what ``PolicyAgent`` on ``ZoneNavEnv`` gives, episode by episode, in a fraction of
    the time (``run_episodes(agent, episodes, seed, detector)`` with the tables' detector: each
    episode's noise is keyed by ``episode_seed(seed, episode id)``, as ``loat-eval``'s). Returns
    ``EpisodeResult`` (``false_done`` included) in the order of ``episodes``.

    ``generator``: sample the policy's actions with it instead of the argmax. ``on_decision(ids,
    zones, searched, chosen_before, steps)``, for analysis, sees every batched decision: (m,)
    arrays over the episodes that made one (their indices in ``episodes``, the zone chosen,
    whether it was a local search or turn (:meth:`VecZoneEnv.searches`), whether the zone had
    been chosen before, the actions it took)."""
    from loat_graph.eval.evaluate import episode_seed
    from loat_graph.metrics import EpisodeResult

    if not episodes:
        return []
    missing = sorted({ep.scene for ep in episodes} - set(tables.index))
    if missing:
        raise ValueError(f"evaluate_vec: scenes {missing[:3]} are not in the zone tables")
    env = VecZoneEnv(tables, min(n, len(episodes)))
    results: list = [None] * len(episodes)
    slot = np.full(env.n, -1)
    hidden = policy.initial_hidden(env.n)
    queue = iter(range(len(episodes)))

    def fill(s: int) -> None:
        i = next(queue, None)
        if i is None:
            return
        ep = episodes[i]
        world = tables.worlds[tables.index[ep.scene]]
        pid = world.graph.pose_id(ep.start)
        if int(world.distances(ep.target)[pid]) != ep.shortest_path:
            raise ValueError(
                f"episode {ep.id}: file says shortest path {ep.shortest_path}, the "
                f"simulator computes {int(world.distances(ep.target)[pid])}"
            )
        env.reset_one(s, ep.scene, ep.target, pid, ep.shortest_path, seed=episode_seed(seed, ep.id))
        slot[s] = i

    for s in range(env.n):
        fill(s)
    while (slot >= 0).any():
        out = policy.act(env.batch(), hidden, deterministic=generator is None, generator=generator)
        zones, live = out.action.numpy(), np.flatnonzero(slot >= 0)
        if on_decision is not None:
            ids, searched = slot[live].copy(), env.searches(zones[live], live)
            chosen_before = env.visited[live, zones[live]].copy()
        res = env.step(zones, slot >= 0)
        if on_decision is not None:
            on_decision(ids, zones[live], searched, chosen_before, res.steps[live])
        hidden = out.hidden
        for s in np.flatnonzero(res.done).tolist():
            ep = episodes[slot[s]]
            results[slot[s]] = EpisodeResult.of(
                ep, env.success[s], env.steps[s], env.called_done[s] and not env.success[s]
            )
            slot[s] = -1
            hidden[0][s] = 0.0
            hidden[1][s] = 0.0
            fill(s)
    return results
