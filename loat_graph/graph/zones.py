"""Zone graphs of a scene: poses clustered into zones, their features, anchors and edges.

A :class:`ZoneGraph` is what HOZ calls a scene graph (Zhang et al. 2021, "Hierarchical
Object-to-Zone Graph for Object Navigation"), built here from the visibility table of every pose
(the offline mapping run) rather than from a learned detector on rendered frames.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from loat_graph.graph.cluster import hoz_distance, hoz_kmeans, make_contiguous, position_kmeans
from loat_graph.graph.observations import (
    MAP_PRIORS,
    category_mask,
    map_prior_mask,
    pose_observations,
)
from loat_graph.scenes import Scene
from loat_graph.sim.grid import POSES_PER_CELL
from loat_graph.sim.world import World

FORMAT = "loat_graph.zone_graph"
FORMAT_VERSION = 1
METHODS = ("position", "hoz")
#: HOZ's proximity radius: two locations are near when their Manhattan distance is <= 0.5 m.
PROXIMITY_RADIUS = 0.5


@dataclass(frozen=True)
class ZoneSettings:
    """Everything that decides a zone graph besides the scene (the Hydra schema of ``conf/graph``).

    Args:
        n_zones: zones per scene K (default 8, as HOZ).
        map_prior: ``landmarks`` | ``none`` | ``full`` (default ``landmarks``).
        method: ``position`` (default: k-means on cell position and view, zones are contiguous
            places the controller can walk to) or ``hoz`` (HOZ's k-means on presence vectors of
            single poses; a cell's 16 poses may land in different zones).
        seed: seed of the clustering (default 0).
        categories: restrict what is recorded to these categories (default all).
        obs_weight: metres one unit of view-frequency difference weighs in ``position`` (default 1).
    """

    n_zones: int = 8
    map_prior: str = "landmarks"
    method: str = "position"
    seed: int = 0
    categories: tuple[str, ...] | None = None
    obs_weight: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.n_zones, (int, np.integer)) or self.n_zones < 1:
            raise ValueError(f"ZoneSettings.n_zones={self.n_zones!r} must be a positive integer")
        if self.map_prior not in MAP_PRIORS:
            raise ValueError(
                f"ZoneSettings.map_prior={self.map_prior!r}; expected one of {MAP_PRIORS}"
            )
        if self.method not in METHODS:
            raise ValueError(f"ZoneSettings.method={self.method!r}; expected one of {METHODS}")
        if self.categories is not None:
            object.__setattr__(self, "categories", tuple(self.categories))


#: The array fields of a ZoneGraph (made read-only on construction).
ZONE_GRAPH_ARRAYS = (
    "cells",
    "pose_zone",
    "recorded",
    "features",
    "full_features",
    "centroid",
    "anchor_pose",
    "proximity",
    "path_length",
)


@dataclass(frozen=True, eq=False)
class ZoneGraph:
    """The zone graph of one scene. Arrays are read-only: online updates work on copies.

    Attributes:
        scene, room_type, split: the scene's name, room type and split.
        n_zones: K.
        vocab: category names (V,) indexing the feature columns.
        cells: (N, 2) int grid cells of the pose graph; pose p lies in cell ``p // 16``.
        grid_size: metres per cell.
        pose_zone: (P,) int zone of every pose of the world's pose graph.
        recorded: (V,) bool categories the map prior records.
        features: (K, V) float32, frequency with which the zone's poses record each category,
            :math:`f_{k,c} = |Z_k|^{-1} \\sum_{p \\in Z_k} o_{p,c}` (zero where not recorded).
        full_features: (K, V) float32, the same over every visible category. Ground truth: use it
            for priors from training scenes and for analysis, never as a policy input.
        centroid: (K, 2) mean position (x, z) of the zone's poses, metres.
        anchor_pose: (K,) pose id the controller walks to (see :func:`choose_anchors`).
        proximity: (K, K) HOZ proximity weight (see :func:`proximity_weights`), diagonal 1.
        path_length: (K, K) int, fewest actions from anchor i to anchor j (no Done).
        object_zone: category -> the zone it is most often recorded in (recorded categories only).
        settings: the :class:`ZoneSettings` and provenance (scene digest, detector).
    """

    scene: str
    room_type: str
    split: str
    n_zones: int
    vocab: tuple[str, ...]
    cells: np.ndarray
    grid_size: float
    pose_zone: np.ndarray
    recorded: np.ndarray
    features: np.ndarray
    full_features: np.ndarray
    centroid: np.ndarray
    anchor_pose: np.ndarray
    proximity: np.ndarray
    path_length: np.ndarray
    object_zone: dict[str, int]
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ZONE_GRAPH_ARRAYS:
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("features", "full_features"):
            f = getattr(self, name)
            if not ((f >= 0.0) & (f <= 1.0)).all():  # NaN fails both
                raise ValueError(
                    f"zone graph of {self.scene}: {name} are frequencies and must lie in "
                    f"[0, 1]; got values in [{np.nanmin(f)}, {np.nanmax(f)}]"
                    + (" and NaN" if np.isnan(f).any() else "")
                )
        k = self.n_zones
        sizes = np.bincount(self.pose_zone, minlength=k)
        if len(sizes) != k or (sizes == 0).any():
            raise ValueError(
                f"zone graph of {self.scene}: zone sizes {sizes.tolist()} do not give "
                f"{k} non-empty zones"
            )

    @property
    def n_poses(self) -> int:
        return int(self.pose_zone.shape[0])

    @property
    def share(self) -> np.ndarray:
        """(K,) fraction of the scene's poses in each zone."""
        return np.bincount(self.pose_zone, minlength=self.n_zones) / self.n_poses

    def members(self, zone: int) -> np.ndarray:
        """Pose ids of a zone, ascending."""
        return np.flatnonzero(self.pose_zone == zone)

    def zone_of(self, pose_id: int) -> int:
        return int(self.pose_zone[pose_id])


def proximity_weights(
    positions: np.ndarray, counts: np.ndarray, radius: float = PROXIMITY_RADIUS
) -> np.ndarray:
    """HOZ's zone proximity: the fraction of location pairs of two zones that are near.

    .. math:: w_{ij} = \\frac{|\\{(a, b) \\in Z_i \\times Z_j : |a_x - b_x| + |a_z - b_z|
              \\le 0.5\\,\\mathrm{m}\\}|}{|Z_i|\\,|Z_j|}, \\qquad w_{ii} = 1

    (HOZ ``graph_generation/main.py``, ``get_distance``). Locations are counted with multiplicity
    (HOZ's locations are poses), so ``counts[k, n]`` is the number of zone-k poses in cell n.

    Shapes: positions (N, 2) metres, counts (K, N) -> (K, K) float64, symmetric.
    """
    pos = np.asarray(positions, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.float64)
    manhattan = np.abs(pos[:, None, :] - pos[None, :, :]).sum(-1)  # (N, N)
    near = (manhattan <= radius + 1e-9).astype(np.float64)
    pairs = counts @ near @ counts.T  # (K, K)
    size = counts.sum(1)
    w = pairs / np.outer(size, size)
    np.fill_diagonal(w, 1.0)
    return w


def choose_anchors(
    obs: np.ndarray,
    pose_zone: np.ndarray,
    features: np.ndarray,
    pose_xz: np.ndarray,
    centroid: np.ndarray,
) -> np.ndarray:
    """The anchor of each zone: the member pose whose recorded view is closest to the zone's
    feature vector by :func:`hoz_distance` (it sees the objects the zone is made of); ties go to
    the pose nearest the centroid, then to the lowest pose id. Under map prior ``none`` every view
    is empty and the anchor is the member pose nearest the centroid.

    Shapes: obs (P, V), pose_zone (P,), features (K, V), pose_xz (P, 2), centroid (K, 2) -> (K,).
    """
    k = len(features)
    anchors = np.empty(k, dtype=np.int64)
    for z in range(k):
        members = np.flatnonzero(pose_zone == z)
        d = hoz_distance(obs[members], features[z : z + 1])[:, 0]
        d = np.round(d, 9)  # float noise must not break ties differently across machines
        near = np.linalg.norm(pose_xz[members] - centroid[z], axis=1).round(9)
        anchors[z] = members[np.lexsort((members, near, d))[0]]
    return anchors


def anchor_path_lengths(world: World, anchors: np.ndarray) -> np.ndarray:
    """(K, K) int64 fewest actions from anchor i to anchor j on the pose graph (-1 unreachable)."""
    dist = dijkstra(world.reverse, directed=True, indices=np.asarray(anchors), unweighted=True)
    out = np.where(np.isfinite(dist), dist, -1).astype(np.int64)  # (K, P): from every pose to j
    return out[:, anchors].T


def canonical_order(labels: np.ndarray, xz: np.ndarray, k: int) -> np.ndarray:
    """Relabel clusters in order of their centroid (x, then z; rounded to 1 mm), so the same
    partition always gets the same zone ids whatever order the clustering found it in.

    Shapes: labels (P,), xz (P, 2) -> (P,) int64."""
    cen = np.stack([xz[labels == c].mean(0) for c in range(k)]).round(3)  # (K, 2)
    order = np.lexsort((np.arange(k), cen[:, 1], cen[:, 0]))  # old label of new zone i
    new = np.empty(k, dtype=np.int64)
    new[order] = np.arange(k)
    return new[labels]


def settings_record(settings: ZoneSettings, detector: Any) -> dict[str, Any]:
    """What a graph's ``settings`` attribute holds besides its scene's digest: the zone settings,
    the format version and the detector (a :class:`~loat_graph.sim.visibility.DetectorConfig`)."""
    return {
        **asdict(settings),
        "categories": None if settings.categories is None else list(settings.categories),
        "format_version": FORMAT_VERSION,
        "detector": asdict(detector),
    }


def settings_digest(settings: ZoneSettings, detector: Any) -> str:
    """sha256 (16 hex digits) of :func:`settings_record`: equal exactly when two builds of the
    same scene give the same graph. ``loat-build-graphs`` writes it into ``summary.json``."""
    doc = json.dumps(settings_record(settings, detector), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def build_zone_graph(scene: Scene, world: World, settings: ZoneSettings) -> ZoneGraph:
    """Cluster a scene's poses into zones and compute features, anchors and edges.

    Args:
        scene: the scene record (``world.scene``; the two must agree).
        world: its simulated world (pose graph, visibility table, detector).
        settings: how the graph is built (:class:`ZoneSettings`, ``conf/graph``).

    Raises ``TypeError`` for arguments of the wrong type (naming the argument and, for the old
    ``build_zone_graph(world, n_zones=...)`` form, the new one), ``ValueError`` when ``world``
    is not ``scene``'s world, when the scene cannot give ``n_zones`` distinct zones (fewer cells,
    or for ``hoz`` fewer distinct views, than zones) and for ``method='hoz'`` with
    ``map_prior='none'`` (nothing to cluster on).
    """
    if isinstance(scene, World):
        raise TypeError(
            "build_zone_graph(scene, world, settings): got a World as scene; call "
            "build_zone_graph(world.scene, world, ZoneSettings(n_zones=..., ...))"
        )
    for name, value, kind in (
        ("scene", scene, Scene),
        ("world", world, World),
        ("settings", settings, ZoneSettings),
    ):
        if not isinstance(value, kind):
            raise TypeError(
                f"build_zone_graph(scene, world, settings): {name} must be a "
                f"{kind.__module__}.{kind.__name__}, got {type(value).__name__}"
                + (" (build one with ZoneSettings(n_zones=...))" if kind is ZoneSettings else "")
            )
    if world.scene is not scene and (
        world.scene.name != scene.name or world.scene.digest() != scene.digest()
    ):
        raise ValueError(
            f"build_zone_graph: world is the world of scene {world.scene.name!r}, not of "
            f"scene {scene.name!r} (or of another version of it); pass world.scene"
        )
    s = settings
    scene, graph, vis = world.scene, world.graph, world.visibility
    vocab, k = tuple(vis.vocab), s.n_zones
    recorded = map_prior_mask(vocab, s.map_prior, scene) & category_mask(vocab, s.categories)
    obs = pose_observations(vis, recorded).astype(np.float32)  # (P, V)
    cell_xz = graph.cell_positions()  # (N, 2)
    rng = np.random.default_rng(s.seed)

    if s.method == "hoz":
        if not recorded.any():
            raise ValueError(
                f"scene {scene.name}: method='hoz' clusters on recorded views, but "
                f"map_prior={s.map_prior!r} records nothing; use method='position'"
            )
        cols = np.flatnonzero(recorded)
        distinct = len(np.unique(obs[:, cols], axis=0))
        if distinct < k:
            raise ValueError(
                f"scene {scene.name}: only {distinct} distinct recorded views for "
                f"n_zones={k} (map_prior={s.map_prior!r}); use fewer zones or "
                "method='position'"
            )
        pose_zone, _ = hoz_kmeans(obs[:, cols], k, rng)
    else:
        if graph.n_cells < k:
            raise ValueError(
                f"scene {scene.name}: {graph.n_cells} reachable cells for "
                f"n_zones={k}; use at most {graph.n_cells} zones"
            )
        cell_obs = obs.reshape(graph.n_cells, POSES_PER_CELL, -1).mean(1)  # (N, V)
        cell_zone = position_kmeans(cell_xz, cell_obs, k, rng, obs_weight=s.obs_weight)
        cell_zone = make_contiguous(graph.cells, cell_zone, k)
        pose_zone = np.repeat(cell_zone, POSES_PER_CELL)

    pose_xz = np.repeat(cell_xz, POSES_PER_CELL, axis=0)  # (P, 2)
    pose_zone = canonical_order(pose_zone, pose_xz, k)
    onehot = np.zeros((k, graph.n_poses), dtype=np.float32)
    onehot[pose_zone, np.arange(graph.n_poses)] = 1.0
    size = onehot.sum(1, keepdims=True)
    if (size == 0).any():  # the clusterings re-seed empty zones; this guards the invariant
        raise RuntimeError(
            f"scene {scene.name}: clustering left zones "
            f"{np.flatnonzero(size[:, 0] == 0).tolist()} empty"
        )
    features = (onehot @ obs) / size  # (K, V)
    full = (onehot @ vis.categories.astype(np.float32)) / size
    centroid = (onehot @ pose_xz) / size
    counts = onehot.reshape(k, graph.n_cells, POSES_PER_CELL).sum(2)  # (K, N)
    anchors = choose_anchors(obs, pose_zone, features, pose_xz, centroid)
    best = features.argmax(0)
    object_zone = {vocab[c]: int(best[c]) for c in np.flatnonzero(features.max(0) > 0)}
    record = settings_record(s, world.detector)
    settings = {  # the order of the keys as before settings_record existed
        **{k: v for k, v in record.items() if k != "detector"},
        "scene_digest": scene.digest(),
        "detector": record["detector"],
    }
    return ZoneGraph(
        scene=scene.name,
        room_type=scene.room_type,
        split=scene.split,
        n_zones=k,
        vocab=vocab,
        cells=graph.cells,
        grid_size=float(graph.grid_size),
        pose_zone=pose_zone.astype(np.int64),
        recorded=recorded,
        features=features.astype(np.float32),
        full_features=full.astype(np.float32),
        centroid=centroid.astype(np.float64),
        anchor_pose=anchors,
        proximity=proximity_weights(cell_xz, counts),
        path_length=anchor_path_lengths(world, anchors),
        object_zone=object_zone,
        settings=settings,
    )
