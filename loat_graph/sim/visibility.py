"""The visibility detector of the protocol, precomputed per (scene, pose) and cached on disk.

An instance is visible from a pose when (1) the horizontal distance from the agent's vertical
axis to the instance's AABB footprint is at most ``max_distance``; (2) some sample point of its
AABB lies inside the horizontal field of view around the heading and the vertical field of view
around the horizon (camera ``camera_height`` above the floor); (3) it is not inside a closed
container of a hiding type. Occlusion by tall furniture is an option (a 2D ray test).
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from loat_graph.paths import cache_dir
from loat_graph.scenes import Scene
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.grid import HORIZONS, N_HEADINGS, PoseGraph

log = logging.getLogger(__name__)

#: Only these containers hide what they hold when closed (a Toilet is "openable" but hides nothing).
HIDING_CONTAINERS = frozenset(
    {"Fridge", "Cabinet", "Drawer", "Microwave", "Safe", "Box", "LaundryHamper"}
)
#: Bumped whenever the cache layout changes (2: categories stored beside instances; 3: a sha256
#: of the key and the packed arrays).
CACHE_VERSION = 3


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of the geometric detector (defaults: the protocol's exact detector).

    Args:
        max_distance: metres from the agent's axis to the AABB footprint (default 1.5).
        hfov, vfov: horizontal and vertical field of view in degrees (default 90, 90).
        camera_height: metres above the floor (default 1.5).
        occlusion: 2D ray test against footprints of tall non-pickupable objects (default off).
        occluder_min_height: top of AABB above the floor, in metres, for an occluder (default 1.0).
        miss_prob: probability that a visible category is not reported at a step (default 0).
        false_positive_prob: probability per category absent from view of a false report (default 0).
            These two draw from the episode's random stream at every call (independent of the
            pose); ``noise`` is the model to compare methods with.
        noise: the noisy detector (:class:`~loat_graph.sim.detector.NoiseModel`: misses by
            distance and apparent size, look-alike confusions, clutter, position noise), keyed by
            episode seed and pose (default None: the exact detector).
    """

    max_distance: float = 1.5
    hfov: float = 90.0
    vfov: float = 90.0
    camera_height: float = 1.5
    occlusion: bool = False
    occluder_min_height: float = 1.0
    miss_prob: float = 0.0
    false_positive_prob: float = 0.0
    # Not in the repr: priors and caches keyed by repr(detector) stay those of the exact detector
    # (the map is built from the exact table; noise is applied online only).
    noise: NoiseModel | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("miss_prob", "false_positive_prob"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"DetectorConfig.{name}={p} must be in [0, 1]")
        if self.max_distance <= 0 or not 0 < self.hfov < 360 or not 0 < self.vfov < 180:
            raise ValueError(f"DetectorConfig: invalid geometry {self}")
        if isinstance(self.noise, dict):  # from a plain mapping (a checkpoint's or a JSON config)
            object.__setattr__(self, "noise", NoiseModel(**self.noise))
        if self.noise is not None and not isinstance(self.noise, NoiseModel):
            raise ValueError(f"DetectorConfig.noise={self.noise!r}: expected a NoiseModel or None")

    @property
    def noisy(self) -> bool:
        """Whether reports can differ from the exact table."""
        return self.noise is not None or self.miss_prob > 0 or self.false_positive_prob > 0

    def geometry_key(self) -> str:
        """Hash of the settings that change the precomputed table (noise is applied online)."""
        geo = {
            k: v
            for k, v in asdict(self).items()
            if k not in ("miss_prob", "false_positive_prob", "noise")
        }
        return hashlib.sha256(json.dumps(geo, sort_keys=True).encode()).hexdigest()[:12]


def hidden_instances(scene: Scene) -> np.ndarray:
    """(M,) bool: instances inside a closed container of a hiding type."""
    by_id = {o.id: o for o in scene.objects}
    hidden = np.zeros(len(scene.objects), dtype=bool)
    for i, o in enumerate(scene.objects):
        for pid in o.parents:
            parent = by_id.get(pid)
            if parent is not None and parent.type in HIDING_CONTAINERS and not parent.is_open:
                hidden[i] = True
    return hidden


def _sample_points(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Sample points of every AABB: a grid of at most 5 x 3 x 5 points, padded by repetition.

    Returns (M, K, 3) points and (M, 2, 2) footprints [[xmin, xmax], [zmin, zmax]].
    """
    pts, foot = [], []
    for o in scene.objects:
        c, s = np.asarray(o.aabb_center), np.maximum(np.asarray(o.aabb_size), 1e-3)
        counts = [
            int(np.clip(np.ceil(s[0] / 0.25) + 1, 2, 5)),
            2 if s[1] < 0.3 else 3,
            int(np.clip(np.ceil(s[2] / 0.25) + 1, 2, 5)),
        ]
        axes = [np.linspace(c[d] - s[d] / 2, c[d] + s[d] / 2, counts[d]) for d in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        pts.append(np.vstack([c[None], grid]))
        foot.append([[c[0] - s[0] / 2, c[0] + s[0] / 2], [c[2] - s[2] / 2, c[2] + s[2] / 2]])
    k = max((len(p) for p in pts), default=1)
    out = (
        np.stack([np.vstack([p, np.repeat(p[:1], k - len(p), 0)]) for p in pts])
        if pts
        else np.zeros((0, 1, 3))
    )
    return out, np.asarray(foot, dtype=np.float64).reshape(-1, 2, 2)


def _segments_blocked(agent: np.ndarray, pts: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Slab test: does the 2D segment agent->point cross a rectangle?

    Shapes: agent (A, 2), pts (A, M, K, 2), rects (R, 2, 2) -> (A, M, K, R) bool.
    """
    d = pts - agent[:, None, None, :]  # (A, M, K, 2)
    t0 = np.zeros(d.shape[:-1] + (len(rects),))
    t1 = np.ones_like(t0)
    for axis in range(2):
        o = agent[:, None, None, None, axis]
        dd = d[..., axis][..., None]
        lo, hi = rects[None, None, None, :, axis, 0], rects[None, None, None, :, axis, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - o) / dd, (hi - o) / dd
        par = np.abs(dd) < 1e-12
        inside = (o >= lo) & (o <= hi)
        tmin = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
        tmax = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
        t0, t1 = np.maximum(t0, tmin), np.minimum(t1, tmax)
    # Crossing strictly before reaching the point (a point inside the rectangle is not blocked).
    return (t0 <= t1) & (t0 < 0.999) & (t1 > 0.0)


def visibility_at(
    scene: Scene,
    positions: np.ndarray,
    cfg: DetectorConfig,
    rotations: np.ndarray | None = None,
    horizons: tuple[int, ...] = HORIZONS,
) -> np.ndarray:
    """Visibility of every instance from agent positions, for every heading and horizon.

    Args:
        positions: (A, 2) agent positions (x, z) in metres.
        rotations: headings in degrees (default: the 8 grid headings).
        horizons: camera horizons in degrees, positive looking down (default 0, 30).
    Returns:
        (A, R, H, M) bool.
    """
    rotations = np.arange(N_HEADINGS) * 45.0 if rotations is None else np.asarray(rotations, float)
    pts, foot = _sample_points(scene)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    a, m = len(positions), len(scene.objects)
    if m == 0:
        return np.zeros((a, len(rotations), len(horizons), 0), dtype=bool)
    ax, az = positions[:, 0, None], positions[:, 1, None]
    gx = np.maximum(np.maximum(foot[None, :, 0, 0] - ax, ax - foot[None, :, 0, 1]), 0.0)
    gz = np.maximum(np.maximum(foot[None, :, 1, 0] - az, az - foot[None, :, 1, 1]), 0.0)
    near = np.hypot(gx, gz) <= cfg.max_distance  # (A, M)
    dx = pts[None, :, :, 0] - ax[:, :, None]  # (A, M, K)
    dz = pts[None, :, :, 2] - az[:, :, None]
    azimuth = np.degrees(np.arctan2(dx, dz))  # 0 faces +z, 90 faces +x
    elevation = np.degrees(np.arctan2(pts[None, :, :, 1] - cfg.camera_height, np.hypot(dx, dz)))
    point_ok = np.ones(dx.shape, dtype=bool)
    if cfg.occlusion:
        tall = [
            i
            for i, o in enumerate(scene.objects)
            if not o.pickupable and o.aabb_center[1] + o.aabb_size[1] / 2 >= cfg.occluder_min_height
        ]
        if tall:
            blocked = _segments_blocked(
                positions,
                np.stack([pts[None, :, :, 0].repeat(a, 0), pts[None, :, :, 2].repeat(a, 0)], -1),
                foot[tall],
            )
            own = np.zeros((m, len(tall)), dtype=bool)
            for j, t in enumerate(tall):
                own[t, j] = True  # an object never occludes itself
            blocked &= ~own[None, :, None, :]
            point_ok = ~blocked.any(-1)
    out = np.zeros((a, len(rotations), len(horizons), m), dtype=bool)
    for r, rot in enumerate(rotations):
        in_h = np.abs((azimuth - rot + 180.0) % 360.0 - 180.0) <= cfg.hfov / 2
        in_h &= point_ok
        for h, hor in enumerate(horizons):
            in_v = np.abs(elevation + hor) <= cfg.vfov / 2
            out[:, r, h] = (in_h & in_v).any(-1) & near
    out &= ~hidden_instances(scene)[None, None, None, :]
    return out


@dataclass(frozen=True, eq=False)
class VisibilityTable:
    """Which instances and categories are visible from each pose of a pose graph.

    Attributes:
        instances: (P, M) bool, instance m visible from pose p.
        categories: (P, V) bool over ``vocab`` (some instance of the category visible).
        vocab: the category names indexing ``categories``.
    """

    instances: np.ndarray
    categories: np.ndarray
    vocab: tuple[str, ...]

    def category_index(self, name: str) -> int:
        try:
            return self.vocab.index(name)
        except ValueError:
            from loat_graph.scenes import check_category

            check_category(name, self.vocab)
            raise


def _category_matrix(scene: Scene, instances: np.ndarray, vocab: tuple[str, ...]) -> np.ndarray:
    """(P, V) bool: some instance of each category visible, an OR over each category's columns.

    Done with ``np.logical_or.reduceat``, not a float matmul with a one-hot matrix, whose BLAS
    threads made it 2 to 5 times slower than this on the busy 2-core machine (docs/scenes.md).
    """
    index = {t: i for i, t in enumerate(vocab)}
    for o in scene.objects:
        if o.type not in index:
            raise ValueError(
                f"scene {scene.name}: object {o.id} has type {o.type!r} outside the "
                "vocabulary; build the vocabulary from the same scene file"
            )
    out = np.zeros((instances.shape[0], len(vocab)), dtype=bool)
    if not scene.objects:
        return out
    col = np.array([index[o.type] for o in scene.objects], dtype=np.int64)  # (M,)
    order = np.argsort(col, kind="stable")
    sorted_col = col[order]
    starts = np.flatnonzero(np.r_[True, sorted_col[1:] != sorted_col[:-1]])
    grouped = np.ascontiguousarray(np.asarray(instances, dtype=bool).T[order])  # (M, P)
    out[:, sorted_col[starts]] = np.logical_or.reduceat(grouped, starts, axis=0).T
    return out


def compute_visibility(
    scene: Scene, graph: PoseGraph, vocab: tuple[str, ...], cfg: DetectorConfig
) -> VisibilityTable:
    vis = visibility_at(scene, graph.cell_positions(), cfg)  # (N, R, H, M)
    inst = vis.reshape(graph.n_poses, -1)
    return VisibilityTable(
        instances=inst, categories=_category_matrix(scene, inst, vocab), vocab=vocab
    )


def _cache_path(scene: Scene, cfg: DetectorConfig, vocab: tuple[str, ...]) -> Path:
    vh = hashlib.sha256("|".join(vocab).encode()).hexdigest()[:8]
    return (
        cache_dir()
        / "visibility"
        / f"{scene.name}-{scene.digest()}-{cfg.geometry_key()}-{vh}-v{CACHE_VERSION}.npz"
    )


def _unpack(z: np.lib.npyio.NpzFile, name: str, shape: tuple[int, int]) -> np.ndarray:
    """A packed bool array of the cache, checked against the shape it must have.

    ``np.unpackbits(count=...)`` pads a short array with zeros, so a truncated array in an
    otherwise valid zip would silently read as "nothing visible": its length is checked first.
    """
    packed = z[name]
    n = shape[0] * shape[1]
    if packed.dtype != np.uint8 or packed.shape != ((n + 7) // 8,):
        raise ValueError(f"{name}: {packed.dtype} {packed.shape}, expected uint8 ({(n + 7) // 8},)")
    return np.unpackbits(packed, count=n).view(bool).reshape(shape)


def _checksum(key: str, instances: np.ndarray, categories: np.ndarray) -> str:
    """sha256 of a cache file's key and packed arrays: zeroed or flipped bits are detected even
    when the arrays keep their shapes."""
    h = hashlib.sha256(key.encode())
    for packed in (instances, categories):
        h.update(f"|{packed.dtype}{packed.shape}|".encode())
        h.update(np.ascontiguousarray(packed).tobytes())
    return h.hexdigest()


def _read_cache(
    path: Path, n_poses: int, n_objects: int, n_vocab: int
) -> tuple[np.ndarray, np.ndarray]:
    """The table stored at ``path``; raises ValueError (or a zip/IO error, or KeyError for a
    missing member) if it is not exactly the table this key names."""
    with np.load(path, allow_pickle=False) as z:
        if str(z["key"]) != path.stem:
            raise ValueError(f"stored key {str(z['key'])!r} != {path.stem!r}")
        packed_inst, packed_cats = z["instances"], z["categories"]
        if str(z["sha256"]) != _checksum(path.stem, packed_inst, packed_cats):
            raise ValueError("checksum mismatch: the arrays were changed after writing")
        inst = _unpack(z, "instances", (n_poses, n_objects))
        cats = _unpack(z, "categories", (n_poses, n_vocab))
    return inst, cats


def load_visibility(
    scene: Scene,
    graph: PoseGraph,
    vocab: tuple[str, ...],
    cfg: DetectorConfig,
    use_cache: bool = True,
) -> VisibilityTable:
    """Visibility from the disk cache, or computed and cached.

    The cache file is named by the scene's digest, the detector geometry, the vocabulary and
    ``CACHE_VERSION``, and stores that name as its key and a sha256 of key and arrays; a file
    that cannot be read, lacks a member, has another key, arrays of the wrong size or another
    checksum is corrupt: it is logged, deleted and rebuilt, never used.
    """
    path = _cache_path(scene, cfg, vocab)
    if use_cache and path.exists():
        try:
            inst, cats = _read_cache(path, graph.n_poses, len(scene.objects), len(vocab))
            return VisibilityTable(instances=inst, categories=cats, vocab=vocab)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, zlib.error) as exc:
            log.warning("visibility cache %s is corrupt (%s); rebuilding it", path, exc)
            path.unlink(missing_ok=True)
    table = compute_visibility(scene, graph, vocab, cfg)
    if use_cache:
        from loat_graph.io import atomic_write

        packed_inst = np.packbits(table.instances.reshape(-1))
        packed_cats = np.packbits(table.categories.reshape(-1))

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez_compressed(
                    f,
                    key=np.array(path.stem),
                    instances=packed_inst,
                    categories=packed_cats,
                    sha256=np.array(_checksum(path.stem, packed_inst, packed_cats)),
                )

        atomic_write(path, write)
    return table
