"""HOZ's sub-goal zone: localise the agent in its room type's prior graph, plan to the zone where
the target is most likely (Dijkstra), and describe the next zone on that path.

As HOZ (Zhang et al. 2021, sec. 3.3): the scene's zone graph is matched to the room-type prior
(:func:`~loat_graph.graph.prior.match_to_prior`), the target zone is the prior zone with the
highest frequency of the target, and the sub-goal is the zone after the current one on the
shortest prior-graph path; it is recomputed at every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from loat_graph.graph import ZoneGraph
from loat_graph.graph.prior import RoomPrior, match_to_prior
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.sim.grid import N_HEADINGS, POSES_PER_CELL

EDGE_COSTS = ("inverse_proximity", "one_minus_proximity", "path_length")
#: Scalars of the sub-goal input: has a sub-goal, in the sub-goal zone, in the target zone,
#: hops left / (K - 1), prior frequency of the target in the sub-goal zone, sin and cos of the
#: bearing of the sub-goal zone's anchor relative to the agent's heading, its distance / 5 m.
N_SUBGOAL_SCALARS = 8
DIST_SCALE_M = 5.0  #: the sub-goal distance feature is metres / this (also used by lowlevel.vec)


def edge_costs(prior: RoomPrior, kind: str = "inverse_proximity") -> np.ndarray:
    """(K, K) edge costs of the prior graph; ``inf`` where zones are not adjacent.

    - ``inverse_proximity`` (default): :math:`c_{ij} = 1 / p_{ij}` for :math:`p_{ij} > 0`.
      Mean proximities over training scenes are small but rarely zero, so with
      :math:`1 - p_{ij}` every direct edge costs about 1 and nearly every path is a single
      hop to the target zone; :math:`1/p` makes a path go through zones that touch.
    - ``one_minus_proximity``: :math:`c_{ij} = 1 - p_{ij}` for :math:`p_{ij} > 0`.
    - ``path_length``: the prior's mean anchor-to-anchor actions (a complete graph).
    """
    if kind not in EDGE_COSTS:
        raise ValueError(f"edge_costs: kind={kind!r}; expected one of {EDGE_COSTS}")
    if kind == "path_length":
        cost = np.asarray(prior.path_length, dtype=np.float64).copy()
    else:
        p = np.asarray(prior.proximity, dtype=np.float64)
        with np.errstate(divide="ignore"):
            cost = np.where(p > 0, 1.0 / p if kind == "inverse_proximity" else 1.0 - p, np.inf)
    np.fill_diagonal(cost, 0.0)
    return cost


def shortest_path(cost: np.ndarray, source: int, target: int) -> list[int]:
    """Dijkstra on a dense (K, K) cost matrix (``inf`` = no edge): the zones from ``source`` to
    ``target``, both included; ties go to the lower zone index. Raises if ``target`` is
    unreachable."""
    k = cost.shape[0]
    dist = np.full(k, np.inf)
    prev = np.full(k, -1, dtype=np.int64)
    done = np.zeros(k, dtype=bool)
    dist[source] = 0.0
    for _ in range(k):
        u = int(np.argmin(np.where(done, np.inf, dist)))
        if not np.isfinite(dist[u]):
            break
        done[u] = True
        if u == target:
            break
        alt = dist[u] + cost[u]
        better = (~done) & (alt < dist)
        dist[better], prev[better] = alt[better], u
    if not np.isfinite(dist[target]):
        raise ValueError(f"shortest_path: zone {target} is not reachable from zone {source}")
    path = [target]
    while path[-1] != source:
        path.append(int(prev[path[-1]]))
    return path[::-1]


@dataclass(frozen=True)
class SubgoalTable:
    """Sub-goals of one room type for every target category.

    Attributes:
        target_zone: (V,) prior zone with the highest frequency of each category (-1: none).
        next_zone: (V, K) next prior zone on the path from each prior zone (itself at the target
            zone; -1 where the category has no target zone).
        hops: (V, K) edges left on that path.
    """

    target_zone: np.ndarray
    next_zone: np.ndarray
    hops: np.ndarray

    @staticmethod
    def build(prior: RoomPrior, kind: str = "inverse_proximity") -> SubgoalTable:
        k, v = prior.features.shape
        cost = edge_costs(prior, kind)
        target_zone = np.where(prior.features.max(0) > 0, prior.features.argmax(0), -1)
        next_zone = np.full((v, k), -1, dtype=np.int64)
        hops = np.zeros((v, k), dtype=np.int64)
        paths: dict[tuple[int, int], list[int]] = {}
        for c in np.flatnonzero(target_zone >= 0):
            for z in range(k):
                key = (z, int(target_zone[c]))
                if key not in paths:
                    paths[key] = shortest_path(cost, *key)
                path = paths[key]
                next_zone[c, z] = path[1] if len(path) > 1 else path[0]
                hops[c, z] = len(path) - 1
        return SubgoalTable(target_zone.astype(np.int64), next_zone, hops)


class ScenePlanner:
    """Per-step sub-goal inputs in one scene: the sub-goal zone's prior features normalised to
    sum 1 (V,) (so ``row @ E`` is its frequency-weighted mean text embedding) and
    :data:`N_SUBGOAL_SCALARS` scalars (see the constant)."""

    def __init__(self, graph: ZoneGraph, prior: RoomPrior, table: SubgoalTable) -> None:
        self.graph, self.prior, self.table = graph, prior, table
        self.to_prior = match_to_prior(graph, prior)  # scene zone -> prior zone
        self.to_scene = np.argsort(self.to_prior)  # prior zone -> scene zone
        self.pose_prior_zone = self.to_prior[graph.pose_zone]  # (P,)
        cells = np.asarray(graph.cells, dtype=np.float64) * graph.grid_size
        self.anchor_xz = cells[
            np.asarray(graph.anchor_pose) // POSES_PER_CELL
        ]  # (K, 2), scene zones
        self.cells_xz = cells
        self.features = np.asarray(prior.features, dtype=np.float32)  # (K, V)
        total = self.features.sum(1, keepdims=True)
        self.rows = np.divide(
            self.features, total, out=np.zeros_like(self.features), where=total > 0
        )
        self.zero_row = np.zeros(self.features.shape[1], np.float32)

    def prior_zone(self, pose_id: int) -> int:
        return int(self.pose_prior_zone[pose_id])

    def subgoal(self, pose_id: int, target: int) -> int:
        """The sub-goal prior zone (-1 when the prior never saw the target in this room type)."""
        return int(self.table.next_zone[target, self.pose_prior_zone[pose_id]])

    def inputs(self, pose_id: int, target: int) -> tuple[np.ndarray, np.ndarray]:
        """(V,) float32 normalised prior features of the sub-goal zone (zeros without one) and
        (N_SUBGOAL_SCALARS,) float32 scalars."""
        cur = int(self.pose_prior_zone[pose_id])
        nxt = int(self.table.next_zone[target, cur])
        out = np.zeros(N_SUBGOAL_SCALARS, np.float32)
        if nxt < 0:
            return self.zero_row, out
        k = self.prior.n_zones
        dx, dz = self.anchor_xz[self.to_scene[nxt]] - self.cells_xz[pose_id // POSES_PER_CELL]
        dist = math.hypot(dx, dz)
        heading = (pose_id // 2) % N_HEADINGS * (2 * math.pi / N_HEADINGS)
        rel = math.atan2(dx, dz) - heading  # bearing 0 faces +z, pi/2 faces +x, as headings
        out[:] = (
            1.0,
            float(cur == nxt),
            float(cur == self.table.target_zone[target]),
            self.table.hops[target, cur] / max(k - 1, 1),
            self.features[nxt, target],
            math.sin(rel) if dist > 0 else 0.0,
            math.cos(rel) if dist > 0 else 0.0,
            dist / DIST_SCALE_M,
        )
        return self.rows[nxt], out


class SubgoalPlanners:
    """``get(scene)`` -> :class:`ScenePlanner`, built once per scene (tables once per room type).

    Args:
        graphs: the scenes' zone graphs and room priors (must use the prior).
        edge_cost: see :func:`edge_costs`. (default ``inverse_proximity``)
    """

    def __init__(self, graphs: SceneGraphs, edge_cost: str = "inverse_proximity") -> None:
        if not graphs.use_prior:
            raise ValueError(
                "SubgoalPlanners: HOZ's sub-goal needs the room-type prior; set "
                "use_prior=true (or lowlevel.subgoal=false)"
            )
        if edge_cost not in EDGE_COSTS:
            raise ValueError(
                f"SubgoalPlanners: edge_cost={edge_cost!r}; expected one of {EDGE_COSTS}"
            )
        self.graphs, self.edge_cost = graphs, edge_cost
        self._tables: dict[str, SubgoalTable] = {}
        self._scenes: dict[str, ScenePlanner] = {}

    def get(self, scene: str) -> ScenePlanner:
        planner = self._scenes.get(scene)
        if planner is None:
            graph = self.graphs.graph(scene)
            prior = self.graphs.priors()[graph.room_type]
            if graph.room_type not in self._tables:
                self._tables[graph.room_type] = SubgoalTable.build(prior, self.edge_cost)
            planner = ScenePlanner(graph, prior, self._tables[graph.room_type])
            self._scenes[scene] = planner
        return planner
