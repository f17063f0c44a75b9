"""The pose graph of a scene: reachable cells x 8 headings x 2 horizons, and the action table.

Poses follow the protocol: heading in 45-degree steps (0 faces +z, 90 faces +x), horizon 0 or 30
(looking down). MoveAhead at a diagonal heading moves 0.25 m in both x and z and is allowed only
where the target cell and both orthogonal neighbours are reachable; a blocked move costs a step
and leaves the pose unchanged. Pose ids are ``(cell * 8 + heading) * 2 + horizon_index``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from loat_graph.scenes import Pose, Scene

N_HEADINGS = 8
HORIZONS = (0, 30)
POSES_PER_CELL = N_HEADINGS * len(HORIZONS)
# (dx, dz) of one MoveAhead per heading index: heading 0 faces +z, heading 2 (90 deg) faces +x.
HEADING_STEPS = np.array([(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)])


class Action(IntEnum):
    """The six actions of SAVN/HOZ, in their order."""

    MOVE_AHEAD = 0
    ROTATE_LEFT = 1
    ROTATE_RIGHT = 2
    LOOK_UP = 3
    LOOK_DOWN = 4
    DONE = 5


N_ACTIONS = len(Action)


def largest_component(cells: np.ndarray) -> np.ndarray:
    """Keep the largest 4-connected piece of a set of integer cells (diagonal moves need both
    orthogonal neighbours, so 4-connectivity is exactly move-connectivity). Sorted by (x, z)."""
    cells = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, 2), axis=0)
    index = {tuple(c): i for i, c in enumerate(cells.tolist())}
    rows, cols = [], []
    for i, (x, z) in enumerate(cells.tolist()):
        for dx, dz in ((1, 0), (0, 1)):
            j = index.get((x + dx, z + dz))
            if j is not None:
                rows.append(i)
                cols.append(j)
    n = len(cells)
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    keep = labels == np.bincount(labels).argmax()
    return cells[keep]


@dataclass(frozen=True, eq=False)
class PoseGraph:
    """Cells of the largest connected component and the deterministic transition table.

    Attributes:
        cells: (N, 2) int cell coordinates (x, z); metres = cells * grid_size.
        next_pose: (P, 6) int32, the pose each action leads to (Done maps a pose to itself).
        n_cells_total: reachable cells before keeping the largest component.
    """

    cells: np.ndarray
    next_pose: np.ndarray
    grid_size: float
    n_cells_total: int

    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def n_poses(self) -> int:
        return int(self.next_pose.shape[0])

    def cell_positions(self) -> np.ndarray:
        """(N, 2) cell centres in metres."""
        return self.cells.astype(np.float64) * self.grid_size

    def pose_id(self, pose: Pose) -> int:
        """Id of a pose; raises ValueError for an unreachable cell or an invalid heading/horizon."""
        cx, cz = round(pose.x / self.grid_size), round(pose.z / self.grid_size)
        if abs(cx * self.grid_size - pose.x) > 1e-6 or abs(cz * self.grid_size - pose.z) > 1e-6:
            raise ValueError(f"pose {pose} is not on the {self.grid_size} m grid")
        cell = self._cell_index().get((cx, cz))
        if cell is None:
            raise ValueError(f"pose {pose}: cell ({pose.x}, {pose.z}) is not reachable "
                             "(not in the scene's largest connected component)")
        if pose.rotation % 45 != 0:
            raise ValueError(f"pose {pose}: rotation must be a multiple of 45 degrees")
        if pose.horizon not in HORIZONS:
            raise ValueError(f"pose {pose}: horizon must be one of {HORIZONS}")
        heading = (pose.rotation // 45) % N_HEADINGS
        return (cell * N_HEADINGS + heading) * len(HORIZONS) + HORIZONS.index(pose.horizon)

    def pose(self, pose_id: int) -> Pose:
        cell, rest = divmod(int(pose_id), POSES_PER_CELL)
        heading, hor = divmod(rest, len(HORIZONS))
        x, z = self.cells[cell]
        return Pose(float(x * self.grid_size), float(z * self.grid_size), heading * 45, HORIZONS[hor])

    def pose_cell(self, pose_ids: np.ndarray | int) -> np.ndarray:
        return np.asarray(pose_ids) // POSES_PER_CELL

    def _cell_index(self) -> dict[tuple[int, int], int]:
        cached = self.__dict__.get("_index")
        if cached is None:
            cached = {tuple(c): i for i, c in enumerate(self.cells.tolist())}
            object.__setattr__(self, "_index", cached)
        return cached


def build_pose_graph(scene: Scene) -> PoseGraph:
    """Build the pose graph of the scene's largest connected component."""
    cells = largest_component(scene.reachable)
    n = len(cells)
    if n == 0:
        raise ValueError(f"scene {scene.name}: no reachable cells")
    index = {tuple(c): i for i, c in enumerate(cells.tolist())}

    def lookup(xz: np.ndarray) -> np.ndarray:
        return np.array([index.get((int(x), int(z)), -1) for x, z in xz], dtype=np.int64)

    # move_cell[c, h]: the cell MoveAhead reaches from cell c at heading h, or c when blocked.
    move_cell = np.empty((n, N_HEADINGS), dtype=np.int64)
    for h, (dx, dz) in enumerate(HEADING_STEPS):
        target = lookup(cells + (dx, dz))
        ok = target >= 0
        if dx != 0 and dz != 0:
            ok &= lookup(cells + (dx, 0)) >= 0
            ok &= lookup(cells + (0, dz)) >= 0
        move_cell[:, h] = np.where(ok, target, np.arange(n))

    n_hor = len(HORIZONS)
    cell = np.repeat(np.arange(n), POSES_PER_CELL)
    heading = np.tile(np.repeat(np.arange(N_HEADINGS), n_hor), n)
    hor = np.tile(np.arange(n_hor), n * N_HEADINGS)

    def pid(c: np.ndarray, h: np.ndarray, v: np.ndarray) -> np.ndarray:
        return (c * N_HEADINGS + h) * n_hor + v

    nxt = np.empty((n * POSES_PER_CELL, N_ACTIONS), dtype=np.int32)
    nxt[:, Action.MOVE_AHEAD] = pid(move_cell[cell, heading], heading, hor)
    nxt[:, Action.ROTATE_LEFT] = pid(cell, (heading - 1) % N_HEADINGS, hor)
    nxt[:, Action.ROTATE_RIGHT] = pid(cell, (heading + 1) % N_HEADINGS, hor)
    nxt[:, Action.LOOK_UP] = pid(cell, heading, np.maximum(hor - 1, 0))
    nxt[:, Action.LOOK_DOWN] = pid(cell, heading, np.minimum(hor + 1, n_hor - 1))
    nxt[:, Action.DONE] = np.arange(n * POSES_PER_CELL)
    return PoseGraph(cells=cells, next_pose=nxt, grid_size=scene.grid_size,
                     n_cells_total=int(len(np.unique(scene.reachable, axis=0))))
