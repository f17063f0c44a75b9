"""Room-type prior graphs: the zone graphs of a room type's training scenes merged by matching zones.

As HOZ's ``graph_generation/main.py`` with ``km_match.py``: zones of different scenes are matched by
a maximum-weight assignment (here scipy's Hungarian solver) and node features and edge weights are
averaged over matched zones. Only training-split scenes enter a prior.
"""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from loat_graph.graph.cluster import hoz_distance
from loat_graph.graph.zones import ZoneGraph
from loat_graph.io import atomic_write_json, read_json

if TYPE_CHECKING:
    from loat_graph.scenes import Scene

PRIOR_FORMAT = "loat_graph.room_prior"
PRIOR_VERSION = 1
#: Settings that must agree between graphs merged into one prior.
_SHARED = ("n_zones", "map_prior", "method", "categories", "obs_weight", "detector")


@dataclass(frozen=True, eq=False)
class RoomPrior:
    """The expected zone graph of a room type.

    Attributes:
        room_type: e.g. ``kitchen``.
        vocab: (V,) category names.
        features: (K, V) float32, mean over training scenes of the matched zones'
            ``full_features`` (what a zone of this kind is expected to contain).
        proximity: (K, K) mean HOZ proximity of matched zone pairs, diagonal 1.
        path_length: (K, K) float mean anchor-to-anchor actions of matched zone pairs.
        share: (K,) mean fraction of a scene's poses in the zone.
        scenes: the training scenes merged, in order.
        assignment: scene -> (K,) prior zone of each of the scene's zones.
        settings: the zone-graph settings shared by the scenes and the matching used.
    """

    room_type: str
    vocab: tuple[str, ...]
    features: np.ndarray
    proximity: np.ndarray
    path_length: np.ndarray
    share: np.ndarray
    scenes: tuple[str, ...]
    assignment: dict[str, np.ndarray]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def n_zones(self) -> int:
        return int(self.features.shape[0])


def match_weights(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """HOZ's matching weight, the inverse of :func:`~loat_graph.graph.cluster.hoz_distance`:
    :math:`w_{ij} = 1 / (\\lVert a_i - b_j \\rVert + 1/(a_i \\cdot b_j + 0.1))`.

    Shapes: a (K, V), b (K', V) -> (K, K')."""
    return 1.0 / hoz_distance(a, b)


def assign(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Maximum-weight matching of the rows of ``a`` to the rows of ``b``: (K,) index into b."""
    rows, cols = linear_sum_assignment(match_weights(a, b), maximize=True)
    out = np.empty(len(a), dtype=np.int64)
    out[rows] = cols
    return out


def _merge(
    graphs: list[ZoneGraph],
    feats: list[np.ndarray],
    perms: list[np.ndarray],
) -> dict[str, np.ndarray]:
    """Average features and edges over matched zones; perms[g][i] is scene zone i's prior zone."""
    invs = [np.argsort(p) for p in perms]  # inv[z]: the scene zone matched to prior zone z
    mean = lambda xs: np.mean(np.stack(xs), axis=0)  # noqa: E731
    return {
        "match": mean([f[inv] for f, inv in zip(feats, invs, strict=True)]),
        "features": mean([g.full_features[inv] for g, inv in zip(graphs, invs, strict=True)]),
        "proximity": mean(
            [g.proximity[np.ix_(inv, inv)] for g, inv in zip(graphs, invs, strict=True)]
        ),
        "path_length": mean(
            [
                g.path_length[np.ix_(inv, inv)].astype(np.float64)
                for g, inv in zip(graphs, invs, strict=True)
            ]
        ),
        "share": mean([g.share[inv] for g, inv in zip(graphs, invs, strict=True)]),
    }


def merge_room(
    graphs: list[ZoneGraph], matching: str = "mean", match_on: str = "full", max_iter: int = 20
) -> RoomPrior:
    """Merge the zone graphs of one room type into a :class:`RoomPrior`.

    Args:
        graphs: graphs of one room type built with the same settings (sorted by scene here).
        matching: ``mean`` (default): match every scene to the running mean of the matched
            zones, starting from the first scene, and repeat until no assignment changes; or
            ``chain`` (HOZ): match scene i+1 to scene i and follow the links from the first scene.
            ``mean`` does not let one odd scene re-route the links of every later scene.
        match_on: ``full`` (default: every visible category; training scenes are fully known) or
            ``recorded`` (only what the map prior recorded, e.g. HOZ's 22 classes).
        max_iter: passes of ``mean`` matching.
    """
    if matching not in ("mean", "chain") or match_on not in ("full", "recorded"):
        raise ValueError(
            f"merge_room: matching={matching!r} (mean | chain), match_on="
            f"{match_on!r} (full | recorded)"
        )
    graphs = sorted(graphs, key=lambda g: g.scene)
    first = graphs[0]
    for g in graphs[1:]:
        if g.room_type != first.room_type or g.vocab != first.vocab:
            raise ValueError(
                f"merge_room: {g.scene} ({g.room_type}) does not share room type and "
                f"vocabulary with {first.scene} ({first.room_type})"
            )
        diff = [k for k in _SHARED if g.settings.get(k) != first.settings.get(k)]
        if diff:
            raise ValueError(
                f"merge_room: {g.scene} and {first.scene} were built with different "
                f"settings {diff}; rebuild them with the same settings"
            )
    feats = [g.full_features if match_on == "full" else g.features for g in graphs]
    k = first.n_zones
    if matching == "chain":
        perms = [np.arange(k)]
        for prev, cur in zip(feats[:-1], feats[1:], strict=True):
            link = assign(prev, cur)  # zone i of the previous scene -> zone of the current one
            perms.append(perms[-1][np.argsort(link)])
    else:
        perms = [np.arange(k)] * len(graphs)
        ref = feats[0]
        for _ in range(max_iter):
            new = [assign(f, ref) for f in feats]
            if all(np.array_equal(a, b) for a, b in zip(new, perms, strict=True)):
                break
            perms = new
            ref = _merge(graphs, feats, perms)["match"]
    m = _merge(graphs, feats, perms)
    np.fill_diagonal(m["proximity"], 1.0)
    settings = {key: first.settings.get(key) for key in _SHARED}
    return RoomPrior(
        room_type=first.room_type,
        vocab=first.vocab,
        features=m["features"].astype(np.float32),
        proximity=m["proximity"],
        path_length=m["path_length"],
        share=m["share"],
        scenes=tuple(g.scene for g in graphs),
        assignment={g.scene: p for g, p in zip(graphs, perms, strict=True)},
        settings={**settings, "matching": matching, "match_on": match_on},
    )


def build_room_priors(
    graphs: list[ZoneGraph],
    matching: str = "mean",
    match_on: str = "full",
) -> dict[str, RoomPrior]:
    """One prior per room type from the **training-split** graphs among ``graphs`` (val and test
    graphs are skipped, so passing every scene's graph is safe); see :func:`merge_room`."""
    by_room: dict[str, list[ZoneGraph]] = defaultdict(list)
    for g in graphs:
        if g.split == "train":
            by_room[g.room_type].append(g)
    if graphs and not by_room:
        raise ValueError(
            "build_room_priors: none of the graphs is from a train-split scene "
            f"(splits {sorted({g.split for g in graphs})}); priors are built from "
            "training scenes only"
        )
    return {room: merge_room(gs, matching, match_on) for room, gs in sorted(by_room.items())}


def match_to_prior(graph: ZoneGraph, prior: RoomPrior) -> np.ndarray:
    """(K,) prior zone of each of the scene's zones, by Hungarian matching on what the scene's map
    prior records (so a val/test scene is matched without ground truth it would not have).

    Fallback: when the map prior records nothing (``none``), zones are matched by their share
    of the scene's poses, :math:`\\min \\sum_i |s_i - \\bar s_{\\pi(i)}|`.
    """
    if graph.vocab != prior.vocab or graph.n_zones != prior.n_zones:
        raise ValueError(
            f"match_to_prior: {graph.scene} has {graph.n_zones} zones over "
            f"{len(graph.vocab)} categories, the {prior.room_type} prior "
            f"{prior.n_zones} over {len(prior.vocab)}; build both with the same "
            "zones and vocabulary"
        )
    if graph.room_type != prior.room_type:
        raise ValueError(
            f"match_to_prior: {graph.scene} is a {graph.room_type}, the prior is "
            f"for {prior.room_type}"
        )
    cols = np.flatnonzero(graph.recorded)
    if len(cols) and graph.features[:, cols].any():
        return assign(graph.features[:, cols], prior.features[:, cols])
    rows, perm = linear_sum_assignment(np.abs(graph.share[:, None] - prior.share[None, :]))
    return perm[np.argsort(rows)].astype(np.int64)


def fill_from_prior(
    graph: ZoneGraph, prior: RoomPrior, match: np.ndarray | None = None
) -> np.ndarray:
    """(K, V) float32 features: the scene's where its map prior records, the matched prior
    zone's expectation where it records nothing."""
    match = match_to_prior(graph, prior) if match is None else np.asarray(match)
    return np.where(graph.recorded[None, :], graph.features, prior.features[match]).astype(
        np.float32
    )


def priors_to_json(priors: dict[str, RoomPrior]) -> dict[str, Any]:
    return {
        "format": PRIOR_FORMAT,
        "version": PRIOR_VERSION,
        "priors": {
            room: {
                "room_type": p.room_type,
                "vocab": list(p.vocab),
                "features": p.features.tolist(),
                "proximity": p.proximity.tolist(),
                "path_length": p.path_length.tolist(),
                "share": p.share.tolist(),
                "scenes": list(p.scenes),
                "assignment": {s: a.tolist() for s, a in p.assignment.items()},
                "settings": p.settings,
            }
            for room, p in priors.items()
        },
    }


def _priors_checksum(priors_doc: Any) -> str:
    """sha256 of the ``priors`` part of a prior file, in a canonical JSON form (floats written as
    Python's shortest round-trip form, so a file read back gives the same text)."""
    text = json.dumps(priors_doc, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def priors_cache_key(
    scenes: Sequence[Scene], vocab: Sequence[str], settings: Any, detector: Any
) -> str:
    """Digest of everything a cached prior file is built from: the training scenes' records
    (name, room type, split and :meth:`Scene.digest`), the vocabulary, the zone settings, the
    detector and the formats and package version that wrote it."""
    from dataclasses import asdict, is_dataclass

    import loat_graph
    from loat_graph.graph.zones import FORMAT_VERSION

    inputs = {
        "formats": [PRIOR_FORMAT, PRIOR_VERSION, FORMAT_VERSION, loat_graph.__version__],
        "scenes": [[s.name, s.room_type, s.split, s.digest()] for s in scenes],
        "vocab": hashlib.sha256("|".join(vocab).encode()).hexdigest(),
        "settings": asdict(settings) if is_dataclass(settings) else settings,
        "detector": repr(detector),
    }
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def save_priors(priors: dict[str, RoomPrior], path: str | Path, key: str | None = None) -> Path:
    """Write ``priors`` as JSON with a checksum of their contents (and ``key``, the digest of the
    inputs, for a cache: :func:`load_priors` with the same key reads it back)."""
    doc = priors_to_json(priors)
    if key is not None:
        doc["key"] = key
    doc["sha256"] = _priors_checksum(doc["priors"])
    return atomic_write_json(path, doc, indent=None)


_PRIOR_KEYS = (
    "room_type",
    "vocab",
    "features",
    "proximity",
    "path_length",
    "share",
    "scenes",
    "assignment",
    "settings",
)


def _prior_from_json(path: Path, room: str, d: Any, n_zones: int | None) -> RoomPrior:
    """One :class:`RoomPrior`, every key and shape checked; ValueError names file, room and key."""
    where = f"{path}: room prior {room!r}"
    if not isinstance(d, dict):
        raise ValueError(f"{where} is a {type(d).__name__}, not an object")
    missing = [k for k in _PRIOR_KEYS if k not in d]
    if missing:
        raise ValueError(f"{where} has no {missing[0]!r}")

    def array(name: str, value: Any, dtype: type) -> np.ndarray:
        try:
            return np.asarray(value, dtype=dtype)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {name} is not an array of numbers ({exc})") from None

    if not isinstance(d["vocab"], list) or not isinstance(d["assignment"], dict):
        raise ValueError(f"{where}: vocab must be a list and assignment an object")
    vocab = tuple(str(v) for v in d["vocab"])
    features = array("features", d["features"], np.float32)
    proximity = array("proximity", d["proximity"], np.float64)
    path_length = array("path_length", d["path_length"], np.float64)
    share = array("share", d["share"], np.float64)
    assignment = {str(s): array(f"assignment/{s}", a, np.int64) for s, a in d["assignment"].items()}
    k = features.shape[0] if features.ndim == 2 else -1
    expected = {
        "features": (features, (k, len(vocab))),
        "proximity": (proximity, (k, k)),
        "path_length": (path_length, (k, k)),
        "share": (share, (k,)),
        **{f"assignment/{s}": (a, (k,)) for s, a in assignment.items()},
    }
    for name, (arr, shape) in expected.items():
        if arr.shape != shape or k < 1:
            raise ValueError(
                f"{where}: {name} has shape {arr.shape}, expected {shape} for "
                f"{k} zones over {len(vocab)} categories"
            )
        if not np.isfinite(arr).all():
            raise ValueError(f"{where}: {name} holds NaN or inf")
    if n_zones is not None and k != n_zones:
        raise ValueError(f"{where}: {k} zones, expected {n_zones}")
    bad = [s for s, a in assignment.items() if sorted(a.tolist()) != list(range(k))]
    if bad or sorted(assignment) != sorted(str(s) for s in d["scenes"]):
        raise ValueError(
            f"{where}: assignment is not a permutation of the zones of each scene "
            f"(scene {bad[0] if bad else 'list differs'})"
        )
    return RoomPrior(
        room_type=str(d["room_type"]),
        vocab=vocab,
        features=features,
        proximity=proximity,
        path_length=path_length,
        share=share,
        scenes=tuple(str(s) for s in d["scenes"]),
        assignment=assignment,
        settings=d["settings"] if isinstance(d["settings"], dict) else {},
    )


def load_priors(
    path: str | Path, key: str | None = None, n_zones: int | None = None
) -> dict[str, RoomPrior]:
    """Read a prior file written by :func:`save_priors`.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` naming the file (and the
    room and key) for anything else that is wrong: not JSON, another format or version, another
    ``key`` than the one given (a cache built from other inputs), a checksum that does not match
    the contents (the checksum is required when ``key`` is given), a missing key, arrays of the
    wrong shape or with NaN or inf, or priors of another ``n_zones``.
    """
    path = Path(path)
    doc = read_json(path)
    if (
        not isinstance(doc, dict)
        or doc.get("format") != PRIOR_FORMAT
        or doc.get("version") != PRIOR_VERSION
    ):
        found = (doc.get("format"), doc.get("version")) if isinstance(doc, dict) else type(doc)
        raise ValueError(
            f"{path}: room prior file {found}; this loat_graph reads "
            f"{PRIOR_FORMAT!r} version {PRIOR_VERSION}; rebuild with loat-build-graphs"
        )
    if key is not None and doc.get("key") != key:
        raise ValueError(
            f"{path}: built from other inputs (key {str(doc.get('key'))[:16]}, expected {key[:16]})"
        )
    if "priors" not in doc or not isinstance(doc["priors"], dict):
        raise ValueError(f"{path}: room prior file without a 'priors' object")
    if "sha256" in doc or key is not None:
        if doc.get("sha256") != _priors_checksum(doc["priors"]):
            raise ValueError(
                f"{path}: checksum mismatch (stored {str(doc.get('sha256'))[:16]}); "
                "the contents were changed or damaged after writing"
            )
    return {room: _prior_from_json(path, room, d, n_zones) for room, d in doc["priors"].items()}
