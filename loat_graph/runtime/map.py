"""The runtime's map: a robot's reachability grid and prior-map landmarks turned into the pose
graph, visibility table and zone graph the benchmark builds for a scene, by the same functions.

The grid's cell ``[i, j]`` lies at ``origin + (i, j) * resolution`` metres. Internally the map
works in a frame shifted by the origin's remainder modulo the resolution, so that cells are
integer multiples of the resolution as in the scene files; for a grid whose origin is such a
multiple (every scene of the benchmark) the two frames agree and the zone graph is the one the
simulator's agents use.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from loat_graph.graph import ZoneGraph, ZoneSettings, build_zone_graph
from loat_graph.graph.prior import RoomPrior, match_to_prior
from loat_graph.policy.zone_env import anchor_distances
from loat_graph.runtime.inputs import Landmark, RobotPose
from loat_graph.scenes import ROOM_TYPES, ObjectInstance, Scene
from loat_graph.sim.grid import HORIZONS, N_HEADINGS, POSES_PER_CELL
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import World, make_world


def grid_cells(
    grid: np.ndarray, resolution: float, origin: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) int cell coordinates of the reachable cells and the (2,) frame offset in metres.

    Raises ``ValueError`` for a grid that is not a 2-D bool array, has no reachable cell, or a
    resolution or origin that is not finite and positive (resolution)."""
    arr = np.asarray(grid)
    if arr.ndim != 2 or arr.dtype != bool:
        raise ValueError(
            f"grid: expected a 2-D numpy bool array (True = reachable), got "
            f"{arr.dtype} of shape {arr.shape}"
        )
    if not arr.any():
        raise ValueError(f"grid: no reachable cell in the {arr.shape[0]} x {arr.shape[1]} grid")
    res = float(resolution)
    if not np.isfinite(res) or res <= 0:
        raise ValueError(f"resolution: {resolution!r} must be a finite number of metres > 0")
    org = np.asarray(origin, dtype=np.float64).reshape(-1)
    if org.shape != (2,) or not np.isfinite(org).all():
        raise ValueError(f"origin: {origin!r} must be two finite numbers (x, z) in metres")
    base = np.round(org / res)
    offset = org - base * res
    ij = np.argwhere(arr).astype(np.int64)
    return ij + base.astype(np.int64), offset


class RuntimeMap:
    """Scene, world and zone graph of a robot's map, and the conversions between its poses and
    the pose graph's ids.

    Args:
        grid, resolution, origin: the reachability grid (see :func:`grid_cells`).
        landmarks: the prior map's objects (categories already in ``vocab``).
        vocab: the policy's categories.
        room_type: one of ``loat_graph.scenes.ROOM_TYPES`` (the prior and the step limit).
        settings: how the zone graph is built (the checkpoint's).
        prior: the room type's prior, or None (zeros).
        detector: the detector geometry (default the protocol's).
        snap_distance: poses up to this many metres from a reachable cell's centre snap to it
            (default: one resolution).
    """

    def __init__(
        self,
        grid: np.ndarray,
        resolution: float,
        origin: Sequence[float],
        landmarks: Sequence[Landmark],
        vocab: tuple[str, ...],
        room_type: str,
        settings: ZoneSettings,
        prior: RoomPrior | None,
        detector: DetectorConfig | None = None,
        snap_distance: float | None = None,
    ) -> None:
        if room_type not in ROOM_TYPES:
            raise ValueError(f"room_type={room_type!r}: expected one of {ROOM_TYPES}")
        cells, self.offset = grid_cells(grid, resolution, origin)
        self.resolution = float(resolution)
        self.snap_distance = self.resolution if snap_distance is None else float(snap_distance)
        objects = tuple(
            ObjectInstance(
                id=f"{m.category}|{i}",
                type=m.category,
                position=(m.x - self.offset[0], m.y, m.z - self.offset[1]),
                aabb_center=(m.x - self.offset[0], m.y, m.z - self.offset[1]),
                aabb_size=(m.size_x, m.size_y, m.size_z),
            )
            for i, m in enumerate(landmarks)
        )
        self.scene = Scene(
            name="runtime",
            room_type=room_type,
            split="test",
            reachable=cells,
            objects=objects,
            grid_size=self.resolution,
        )
        try:
            self.world: World = make_world(
                self.scene, detector or DetectorConfig(), vocab=vocab, use_cache=False
            )
        except ValueError as exc:
            raise ValueError(f"grid: {exc}") from None
        self.graph: ZoneGraph = build_zone_graph(self.scene, self.world, settings)
        k, v = self.graph.features.shape
        self.prior = (
            np.zeros((k, v), np.float32)
            if prior is None
            else prior.features[match_to_prior(self.graph, prior)].astype(np.float32)
        )
        self.anchor_dist = anchor_distances(self.graph, self.world)  # (K, P)
        g = self.world.graph
        self._xz = g.cell_positions()  # (N, 2) internal frame
        self._index = {tuple(c): i for i, c in enumerate(g.cells.tolist())}

    def pose_id(self, pose: RobotPose) -> int:
        """The pose id a robot pose snaps to: the nearest reachable cell of the largest component
        (within ``snap_distance``), the nearest of the 8 headings and of the horizons 0 and 30.
        Raises ``ValueError`` naming the pose when it is off the grid."""
        x, z = pose.x - self.offset[0], pose.z - self.offset[1]
        cell = self._index.get((round(x / self.resolution), round(z / self.resolution)))
        d = 0.0
        if cell is None:
            dist = np.hypot(self._xz[:, 0] - x, self._xz[:, 1] - z)
            cell, d = int(np.argmin(dist)), float(np.min(dist))
        if d > self.snap_distance + 1e-9:
            raise ValueError(
                f"pose {pose}: off the reachability grid; the nearest reachable cell "
                f"(of the grid's largest connected piece) is {d:.2f} m away, more "
                f"than snap_distance={self.snap_distance} m"
            )
        heading = int(round(pose.yaw / (360.0 / N_HEADINGS))) % N_HEADINGS
        hor = int(np.argmin([abs(pose.horizon - h) for h in HORIZONS]))
        return (cell * N_HEADINGS + heading) * len(HORIZONS) + hor

    def pose_of(self, pose_id: int) -> RobotPose:
        """The robot pose (map frame) of a pose id."""
        cell, rest = divmod(int(pose_id), POSES_PER_CELL)
        heading, hor = divmod(rest, len(HORIZONS))
        x, z = self._xz[cell] + self.offset
        return RobotPose(float(x), float(z), heading * 360.0 / N_HEADINGS, float(HORIZONS[hor]))

    def to_internal(self, x: float, z: float) -> tuple[float, float]:
        return x - float(self.offset[0]), z - float(self.offset[1])
