"""A noisy detector: misses that grow with distance and shrinking apparent size, look-alike
confusions, clutter and position noise, all a deterministic function of (episode seed, pose).

Every random draw is a hash of the episode's seed, the pose id, the category and a stream number
(:func:`uniforms`), so two methods run on the same episode meet exactly the same detections at
the same pose, whatever they did before (paired comparisons stay valid), and a batch of episodes
is one vectorised call (:func:`noisy_detections`). The model and its parameters are described in
docs/detectors.md.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from loat_graph.sim.grid import HORIZONS, N_HEADINGS, POSES_PER_CELL

if TYPE_CHECKING:
    from loat_graph.sim.world import World

#: Look-alike pairs derived from the shipped text embeddings (``all-MiniLM-L6-v2`` over the
#: iTHOR vocabulary): the pairs of categories that are each other's nearest neighbour with a
#: cosine similarity of at least :data:`EMBEDDING_THRESHOLD`, less :data:`NOT_LOOK_ALIKES`.
#: ``tests/sim/test_detector_confusion.py`` derives them again from the cache.
EMBEDDING_THRESHOLD = 0.65
EMBEDDING_PAIRS = (
    ("ArmChair", "Chair"),
    ("Bathtub", "BathtubBasin"),
    ("Bed", "DogBed"),
    ("Bottle", "WineBottle"),
    ("Box", "TissueBox"),
    ("ButterKnife", "Knife"),
    ("CoffeeMachine", "CoffeeTable"),
    ("Cup", "Mug"),
    ("Curtains", "ShowerCurtain"),
    ("DeskLamp", "FloorLamp"),
    ("Desktop", "Laptop"),
    ("DiningTable", "SideTable"),
    ("GarbageBag", "GarbageCan"),
    ("HandTowel", "Towel"),
    ("HandTowelHolder", "TowelHolder"),
    ("Pen", "Pencil"),
    ("PepperShaker", "SaltShaker"),
    ("RoomDecor", "TableTopDecor"),
    ("Shelf", "ShelvingUnit"),
    ("Sink", "SinkBasin"),
    ("SoapBar", "SoapBottle"),
    ("StoveBurner", "StoveKnob"),
    ("ToiletPaper", "ToiletPaperHanger"),
)
#: Embedding neighbours that are related by use or place but do not look alike.
NOT_LOOK_ALIKES = (
    ("CoffeeMachine", "CoffeeTable"),
    ("StoveBurner", "StoveKnob"),
    ("ToiletPaper", "ToiletPaperHanger"),
)
#: Look-alikes that text embeddings miss (same shape or size class, seen on the same surfaces).
HAND_PAIRS = (
    ("Pillow", "TeddyBear"),
    ("Apple", "Tomato"),
    ("Kettle", "Pot"),
    ("Pan", "Pot"),
    ("Bowl", "Plate"),
    ("Fork", "Spoon"),
    ("CellPhone", "RemoteControl"),
    ("Book", "Laptop"),
    ("AlarmClock", "Watch"),
)
#: Hash streams: one per kind of draw, so they never share uniforms.
(STREAM_DETECT, STREAM_POS_A, STREAM_POS_B, STREAM_CLUTTER_RANGE, STREAM_CLUTTER_BEARING) = range(
    1, 6
)
#: Probabilities are stored as multiples of 1 / PROB_SCALE (uint16).
PROB_SCALE = 65535

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@dataclass(frozen=True)
class NoiseModel:
    r"""Misses, look-alike confusions, clutter and position noise of a detector (the defaults are
    ``conf/detector/realistic``).

    An instance visible from a pose (the exact detector's rule) is reported with probability

    .. math:: p = r \cdot \frac{\theta^k}{\theta^k + \theta_{50}^k}
              \cdot \left(1 - \beta \min(1, d / d_{max})\right)

    with :math:`\theta` its apparent size (the angle its AABB diagonal spans from the camera, in
    degrees), :math:`d` the horizontal distance to its footprint and :math:`d_{max}` the
    detector's ``max_distance``; a category is reported when one of its visible instances is.
    A category is also reported, with probability ``look_alike_rate`` times that of the look-alike,
    for every visible look-alike (:func:`look_alike_matrix`), and with probability
    ``clutter_rate`` in any view. The position of a report is its instance's AABB centre (a
    look-alike's, or a point of the view for clutter) plus Gaussian noise of standard deviation
    :math:`\sigma_0 + \sigma_1 D` metres, :math:`D` the distance from the agent.

    Args:
        recall: :math:`r`, the probability for a large, near object (default 0.95).
        half_size_deg: :math:`\theta_{50}`, the apparent size at which the size factor is 1/2
            (default 4 degrees, about 28 pixels of a 640-pixel, 90-degree image).
        size_slope: :math:`k`, the steepness of the size factor (default 3).
        distance_drop: :math:`\beta`, the share lost at ``max_distance`` (default 0.3).
        look_alike_rate: probability of also reporting the partner of a detected look-alike
            (default 0.1).
        clutter_rate: probability per category and view of a report out of nothing (default 2e-4).
        position_sigma: :math:`\sigma_0` in metres (default 0.05).
        position_sigma_per_m: :math:`\sigma_1` (default 0.05).
    """

    recall: float = 0.95
    half_size_deg: float = 4.0
    size_slope: float = 3.0
    distance_drop: float = 0.3
    look_alike_rate: float = 0.1
    clutter_rate: float = 2e-4
    position_sigma: float = 0.05
    position_sigma_per_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("recall", "distance_drop", "look_alike_rate", "clutter_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"NoiseModel.{name}={v} must be in [0, 1]")
        for name in ("half_size_deg", "size_slope"):
            if not getattr(self, name) > 0:
                raise ValueError(f"NoiseModel.{name}={getattr(self, name)} must be > 0")
        for name in ("position_sigma", "position_sigma_per_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"NoiseModel.{name}={getattr(self, name)} must be >= 0")


def detection_probability(
    distance: np.ndarray, apparent_size_deg: np.ndarray, noise: NoiseModel, max_distance: float
) -> np.ndarray:
    """The per-view probability of reporting a visible instance (the curve of
    :class:`NoiseModel`). Shapes: any broadcastable arrays -> their broadcast shape."""
    theta = np.maximum(np.asarray(apparent_size_deg, np.float64), 1e-9)
    size = 1.0 / (1.0 + (noise.half_size_deg / theta) ** noise.size_slope)
    near = 1.0 - noise.distance_drop * np.clip(
        np.asarray(distance, np.float64) / max_distance, 0.0, 1.0
    )
    return noise.recall * size * near


def look_alike_pairs() -> tuple[tuple[str, str], ...]:
    """The confusion table: the embedding pairs less the excluded ones, plus the hand list."""
    drop = set(NOT_LOOK_ALIKES)
    return tuple(p for p in EMBEDDING_PAIRS if p not in drop) + HAND_PAIRS


def look_alike_matrix(vocab: tuple[str, ...]) -> np.ndarray:
    """(V, V) bool, symmetric: ``[a, b]`` when b is a look-alike of a (pairs outside ``vocab``
    are left out)."""
    index = {c: i for i, c in enumerate(vocab)}
    out = np.zeros((len(vocab), len(vocab)), dtype=bool)
    for a, b in look_alike_pairs():
        if a in index and b in index:
            out[index[a], index[b]] = out[index[b], index[a]] = True
    return out


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    x = x ^ (x >> np.uint64(30))
    x = x * _MIX1
    x = x ^ (x >> np.uint64(27))
    x = x * _MIX2
    return x ^ (x >> np.uint64(31))


def uniforms(seeds: np.ndarray, pose_ids: np.ndarray, stream: int, n: int) -> np.ndarray:
    """(len, n) float64 in [0, 1): a hash of (seed, pose id, stream, column), one row per
    (seed, pose) pair. The same arguments always give the same numbers."""
    seeds = np.asarray(seeds, dtype=np.int64).astype(np.uint64).reshape(-1)
    poses = np.asarray(pose_ids, dtype=np.int64).astype(np.uint64).reshape(-1)
    with np.errstate(over="ignore"):
        key = _mix(_mix(seeds * _GOLDEN + np.uint64(stream)) ^ (poses + np.uint64(1)) * _MIX1)
        cols = (np.arange(1, n + 1, dtype=np.uint64) * _GOLDEN)[None, :]
        h = _mix(key[:, None] ^ cols)
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 2**53)


@dataclass(frozen=True, eq=False)
class DetectionTable:
    """Per-pose report probabilities of a scene under a noise model.

    Attributes:
        prob: (P, V) uint16, P(category reported at pose) * ``PROB_SCALE``.
    """

    prob: np.ndarray

    @staticmethod
    def concatenate(tables: list[DetectionTable]) -> DetectionTable:
        """The tables of several scenes stacked (rows ``offset[s] + p``, as ``ZoneTables``)."""
        return DetectionTable(np.concatenate([t.prob for t in tables]))


def noisy_detections(
    table: DetectionTable, pose_ids: np.ndarray, seeds: np.ndarray, rows: np.ndarray | None = None
) -> np.ndarray:
    """What the noisy detector reports at ``pose_ids`` in the episodes of ``seeds``.

    Args:
        table: :func:`detection_table` of the scene (or ``DetectionTable.concatenate`` of several).
        pose_ids: (n,) pose ids within each episode's scene (they key the noise).
        seeds: (n,) episode seeds (``GridNavEnv``'s seed).
        rows: (n,) rows of ``table`` (default ``pose_ids``; ``offset + pose_ids`` for a
            concatenated table).
    Returns:
        (n, V) bool, equal row for row to ``Detector(world, ...)`` with the same seed.
    """
    pose_ids = np.asarray(pose_ids, dtype=np.int64).reshape(-1)
    rows = pose_ids if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
    prob = table.prob[rows]  # (n, V)
    u = uniforms(seeds, pose_ids, STREAM_DETECT, prob.shape[1])
    return u * PROB_SCALE < prob


def _instance_geometry(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, 3) AABB centres, (M,) AABB diagonals, (M, 2, 2) footprints, (M,) category index."""
    objs = world.scene.objects
    index = {c: i for i, c in enumerate(world.vocab)}
    centre = np.array([o.aabb_center for o in objs], dtype=np.float64).reshape(-1, 3)
    size = np.array([o.aabb_size for o in objs], dtype=np.float64).reshape(-1, 3)
    foot = np.stack(
        [centre[:, [0, 2]] - size[:, [0, 2]] / 2, centre[:, [0, 2]] + size[:, [0, 2]] / 2], -1
    )  # (M, 2, [min, max])
    cat = np.array([index[o.type] for o in objs], dtype=np.int64)
    return centre, np.linalg.norm(size, axis=1), foot, cat


def instance_probabilities(world: World, noise: NoiseModel) -> np.ndarray:
    """(N, M) per-view probability of reporting each instance from each cell, were it visible
    (:func:`detection_probability` of its footprint distance and apparent size)."""
    cfg = world.detector
    centre, diag, foot, _ = _instance_geometry(world)
    xz = world.graph.cell_positions()  # (N, 2)
    ax, az = xz[:, 0, None], xz[:, 1, None]
    gx = np.maximum(np.maximum(foot[None, :, 0, 0] - ax, ax - foot[None, :, 0, 1]), 0.0)
    gz = np.maximum(np.maximum(foot[None, :, 1, 0] - az, az - foot[None, :, 1, 1]), 0.0)
    d_foot = np.hypot(gx, gz)  # (N, M)
    d_cam = np.sqrt(
        (centre[None, :, 0] - ax) ** 2
        + (centre[None, :, 2] - az) ** 2
        + (centre[None, :, 1] - cfg.camera_height) ** 2
    )
    theta = np.degrees(2.0 * np.arctan(diag[None, :] / (2.0 * np.maximum(d_cam, 0.1))))
    return detection_probability(d_foot, theta, noise, cfg.max_distance)


def _compute_table(world: World, noise: NoiseModel) -> DetectionTable:
    inst = world.visibility.instances  # (P, M)
    p_inst = instance_probabilities(world, noise)  # (N, M)
    cell = np.arange(inst.shape[0]) // POSES_PER_CELL
    _, _, _, cat = _instance_geometry(world)
    v = len(world.vocab)
    onehot = np.zeros((len(cat), v))
    onehot[np.arange(len(cat)), cat] = 1.0
    log_miss = np.where(inst, np.log1p(-np.minimum(p_inst[cell], 1 - 1e-12)), 0.0)  # (P, M)
    p_true = -np.expm1(log_miss @ onehot)  # (P, V)
    alike = look_alike_matrix(world.vocab).astype(np.float64)
    p_conf = -np.expm1(np.log1p(-noise.look_alike_rate * np.minimum(p_true, 1 - 1e-12)) @ alike)
    p = 1.0 - (1.0 - p_true) * (1.0 - p_conf) * (1.0 - noise.clutter_rate)
    return DetectionTable(np.rint(np.clip(p, 0.0, 1.0) * PROB_SCALE).astype(np.uint16))


_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def detection_table(world: World, noise: NoiseModel) -> DetectionTable:
    """The scene's :class:`DetectionTable` under ``noise`` (memoised per world and model)."""
    per_world = _TABLES.setdefault(world, {})
    table = per_world.get(noise)
    if table is None:
        table = per_world[noise] = _compute_table(world, noise)
    return table


def pose_view(world: World, pose_id: int) -> tuple[float, float, float, int]:
    """(x, z, heading in degrees, horizon in degrees) of a pose id."""
    cell, rest = divmod(int(pose_id), POSES_PER_CELL)
    heading, hor = divmod(rest, len(HORIZONS))
    x, z = world.graph.cells[cell] * world.graph.grid_size
    return float(x), float(z), heading * 360.0 / N_HEADINGS, HORIZONS[hor]


def detection_positions(
    world: World, noise: NoiseModel | None, pose_id: int, detected: np.ndarray, seed: int
) -> np.ndarray:
    """(V, 2) estimated (x, z) of every reported category at a pose, NaN where none is reported.

    A reported category takes the AABB centre of its nearest visible instance; failing that, of
    the nearest visible look-alike; failing that (clutter), a point of the view at a hashed
    bearing and range. With a noise model the position gets Gaussian noise (Box-Muller on hashed
    uniforms) of standard deviation ``position_sigma + position_sigma_per_m * distance``.
    """
    cfg = world.detector
    v = len(world.vocab)
    out = np.full((v, 2), np.nan)
    cats = np.flatnonzero(np.asarray(detected, dtype=bool))
    if len(cats) == 0:
        return out
    centre, _, _, cat = _instance_geometry(world)
    x, z, heading, _ = pose_view(world, pose_id)
    visible = world.visibility.instances[pose_id]  # (M,)
    dist = np.hypot(centre[:, 0] - x, centre[:, 2] - z)
    alike = look_alike_matrix(world.vocab)
    key_seed, key_pose = np.array([seed]), np.array([pose_id])
    rng_r = uniforms(key_seed, key_pose, STREAM_CLUTTER_RANGE, v)[0]
    rng_b = uniforms(key_seed, key_pose, STREAM_CLUTTER_BEARING, v)[0]
    for c in cats:
        own = np.flatnonzero(visible & (cat == c))
        if len(own) == 0:
            own = np.flatnonzero(visible & alike[c, cat])
        if len(own):
            m = own[np.argmin(dist[own])]
            out[c] = centre[m, 0], centre[m, 2]
        else:  # clutter: somewhere in the view
            r = 0.5 + rng_r[c] * max(cfg.max_distance - 0.5, 0.0)
            b = np.radians(heading + (rng_b[c] - 0.5) * cfg.hfov)
            out[c] = x + r * np.sin(b), z + r * np.cos(b)
    if noise is not None and (noise.position_sigma > 0 or noise.position_sigma_per_m > 0):
        u1 = np.maximum(uniforms(key_seed, key_pose, STREAM_POS_A, v)[0], 1e-300)
        u2 = uniforms(key_seed, key_pose, STREAM_POS_B, v)[0]
        radius = np.sqrt(-2.0 * np.log(u1))
        gauss = np.stack([radius * np.cos(2 * np.pi * u2), radius * np.sin(2 * np.pi * u2)], -1)
        reach = np.hypot(out[:, 0] - x, out[:, 1] - z)
        sigma = noise.position_sigma + noise.position_sigma_per_m * reach
        out[cats] += gauss[cats] * sigma[cats, None]
    return out
