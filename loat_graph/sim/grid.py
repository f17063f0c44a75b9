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


class CellIndex:
    """Dense lookup from integer cell (x, z) to its row in a cell array, -1 where there is none.

    An array over the cells' bounding box, padded by one cell on every side so that the
    neighbours of any listed cell (|dx|, |dz| <= 1) index it without a bounds check; a dict of
    tuples would cost a Python call per cell and dominate building the pose graph.
    """

    #: Largest bounding box (in cells) indexed densely: 256 MiB of int64; iTHOR needs at most 1085.
    MAX_BOX_CELLS = 2**25

    def __init__(self, cells: np.ndarray) -> None:
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        self.origin = (cells.min(0) if len(cells) else np.zeros(2, np.int64)) - 1  # (2,)
        shape = (cells.max(0) - self.origin + 2) if len(cells) else np.full(2, 2)
        if int(shape[0]) * int(shape[1]) > self.MAX_BOX_CELLS:
            raise ValueError(
                f"reachable cells span a box of {int(shape[0])} x {int(shape[1])} "
                f"cells (more than {self.MAX_BOX_CELLS}); check their units: "
                "'reachable' holds cell indices (metres / grid_size), not metres"
            )
        self.grid = np.full(tuple(int(v) for v in shape), -1, dtype=np.int64)  # (X, Z)
        self.grid[cells[:, 0] - self.origin[0], cells[:, 1] - self.origin[1]] = np.arange(
            len(cells)
        )

    def neighbours(self, cells: np.ndarray, dx: int, dz: int) -> np.ndarray:
        """(N,) row of each listed cell shifted by (dx, dz), |dx|, |dz| <= 1; -1 if absent."""
        return self.grid[cells[:, 0] - self.origin[0] + dx, cells[:, 1] - self.origin[1] + dz]

    def get(self, x: int, z: int) -> int | None:
        """Row of any cell (x, z), or None where the cell is not listed."""
        i, j = x - int(self.origin[0]), z - int(self.origin[1])
        if 0 <= i < self.grid.shape[0] and 0 <= j < self.grid.shape[1] and self.grid[i, j] >= 0:
            return int(self.grid[i, j])
        return None


def unique_cells(cells: np.ndarray) -> np.ndarray:
    """(N, 2) int64 distinct cells sorted by (x, z): ``np.unique(cells, axis=0)``, done on one
    int64 key per cell because the row-wise unique is several times slower."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        return cells
    lo = cells.min(0)
    width = int(cells[:, 1].max() - lo[1]) + 1
    key = np.unique((cells[:, 0] - lo[0]) * width + (cells[:, 1] - lo[1]))
    return np.stack([key // width + lo[0], key % width + lo[1]], axis=1)


def largest_component(cells: np.ndarray) -> np.ndarray:
    """Keep the largest 4-connected piece of a set of integer cells (diagonal moves need both
    orthogonal neighbours, so 4-connectivity is exactly move-connectivity). Sorted by (x, z)."""
    cells = unique_cells(cells)
    n = len(cells)
    if n == 0:
        return cells
    index = CellIndex(cells)
    rows, cols = [], []
    for dx, dz in ((1, 0), (0, 1)):
        j = index.neighbours(cells, dx, dz)
        ok = j >= 0
        rows.append(np.flatnonzero(ok))
        cols.append(j[ok])
    rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)
    adj = csr_matrix((np.ones(len(rows_a)), (rows_a, cols_a)), shape=(n, n))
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
        cell = self._cell_index().get(cx, cz)
        if cell is None:
            raise ValueError(
                f"pose {pose}: cell ({pose.x}, {pose.z}) is not reachable "
                "(not in the scene's largest connected component)"
            )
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
        return Pose(
            float(x * self.grid_size), float(z * self.grid_size), heading * 45, HORIZONS[hor]
        )

    def pose_cell(self, pose_ids: np.ndarray | int) -> np.ndarray:
        return np.asarray(pose_ids) // POSES_PER_CELL

    def _cell_index(self) -> CellIndex:
        cached = self.__dict__.get("_index")
        if cached is None:
            cached = CellIndex(self.cells)
            object.__setattr__(self, "_index", cached)
        return cached


def build_pose_graph(scene: Scene) -> PoseGraph:
    """Build the pose graph of the scene's largest connected component."""
    try:
        cells = largest_component(scene.reachable)
    except ValueError as exc:
        raise ValueError(f"scene {scene.name}: {exc}") from None
    n = len(cells)
    if n == 0:
        raise ValueError(f"scene {scene.name}: no reachable cells")
    index = CellIndex(cells)
    # move_cell[c, h]: the cell MoveAhead reaches from cell c at heading h, or c when blocked.
    move_cell = np.empty((n, N_HEADINGS), dtype=np.int64)
    for h, (dx, dz) in enumerate(HEADING_STEPS):
        target = index.neighbours(cells, dx, dz)
        ok = target >= 0
        if dx != 0 and dz != 0:
            ok &= index.neighbours(cells, dx, 0) >= 0
            ok &= index.neighbours(cells, 0, dz) >= 0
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
    graph = PoseGraph(
        cells=cells,
        next_pose=nxt,
        grid_size=scene.grid_size,
        n_cells_total=len(unique_cells(scene.reachable)),
    )
    object.__setattr__(graph, "_index", index)  # reused by pose_id
    return graph
