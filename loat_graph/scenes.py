"""iTHOR scenes: the committed scene file, its JSON schema, frozen records, splits and vocabulary.

The file format is documented in docs/scenes.md; a user can bring scenes of their own in it.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import re
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from math import isfinite
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np

from loat_graph.io import read_json
from loat_graph.paths import data_dir

FORMAT = "loat_graph.scenes"
SCHEMA_VERSION = 1
ROOM_TYPES = ("kitchen", "living_room", "bedroom", "bathroom")
ROOM_BASE = {"kitchen": 0, "living_room": 200, "bedroom": 300, "bathroom": 400}
SPLITS = {
    "train": tuple(range(1, 21)),
    "val": (21, 23, 25, 27, 29),
    "test": (22, 24, 26, 28, 30),
}

_vec3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
SCENE_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "loat_graph scene file",
    "type": "object",
    "required": ["format", "version", "grid_size", "scenes"],
    "properties": {
        "format": {"const": FORMAT},
        "version": {"const": SCHEMA_VERSION},
        "grid_size": {"type": "number", "exclusiveMinimum": 0},
        "source": {"type": "object"},
        "scenes": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["name", "room_type", "reachable", "objects"],
                "properties": {
                    "name": {"type": "string", "minLength": 1},
                    "room_type": {"type": "string", "minLength": 1},
                    "split": {"enum": ["train", "val", "test"]},
                    "reachable": {
                        "type": "array",
                        "minItems": 1,
                        "items": {
                            "type": "array",
                            "items": {"type": "integer"},
                            "minItems": 2,
                            "maxItems": 2,
                        },
                    },
                    "objects": {
                        "type": "array",
                        "items": {
                            "type": "object",
                            "required": ["id", "type", "position", "aabb_center", "aabb_size"],
                            "properties": {
                                "id": {"type": "string"},
                                "type": {"type": "string", "minLength": 1},
                                "position": _vec3,
                                "rotation": _vec3,
                                "aabb_center": _vec3,
                                "aabb_size": _vec3,
                                "parents": {"type": "array", "items": {"type": "string"}},
                                "pickupable": {"type": "boolean"},
                                "receptacle": {"type": "boolean"},
                                "openable": {"type": "boolean"},
                                "is_open": {"type": "boolean"},
                            },
                        },
                    },
                    "openable_poses": {
                        "type": "array",
                        "items": {
                            "type": "object",
                            "required": [
                                "object_type",
                                "object_position",
                                "position",
                                "rotation",
                                "horizon",
                            ],
                        },
                    },
                },
            },
        },
    },
}


@dataclass(frozen=True)
class ObjectInstance:
    """One object of a scene (AI2-THOR metadata, trimmed). Positions in metres, world frame."""

    id: str
    type: str
    position: tuple[float, float, float]
    aabb_center: tuple[float, float, float]
    aabb_size: tuple[float, float, float]
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    parents: tuple[str, ...] = ()
    pickupable: bool = False
    receptacle: bool = False
    openable: bool = False
    is_open: bool = False


@dataclass(frozen=True)
class OpenablePose:
    """ALFRED's interaction pose for a receptacle: the receptacle should be visible from it."""

    object_type: str
    object_position: tuple[float, float, float]
    position: tuple[float, float]
    rotation: int
    horizon: int


@dataclass(frozen=True, eq=False)
class Scene:
    """A room: its reachable grid cells (integer multiples of ``grid_size``) and its objects."""

    name: str
    room_type: str
    split: str
    reachable: np.ndarray  # (N, 2) int cell coordinates (x, z)
    objects: tuple[ObjectInstance, ...]
    grid_size: float = 0.25
    openable_poses: tuple[OpenablePose, ...] = ()

    @property
    def categories(self) -> tuple[str, ...]:
        return tuple(sorted({o.type for o in self.objects}))

    def digest(self) -> str:
        """A hash of everything the simulator reads, used as a cache key."""
        h = hashlib.sha256()
        h.update(f"{self.name}|{self.grid_size}".encode())
        h.update(np.ascontiguousarray(self.reachable, dtype=np.int64).tobytes())
        for o in self.objects:
            h.update(
                repr(
                    (
                        o.id,
                        o.type,
                        o.aabb_center,
                        o.aabb_size,
                        o.parents,
                        o.pickupable,
                        o.openable,
                        o.is_open,
                    )
                ).encode()
            )
        return h.hexdigest()[:16]


@dataclass(frozen=True)
class Pose:
    """Agent pose: cell position in metres, heading in degrees (0 faces +z, 90 faces +x),
    camera horizon in degrees (positive looks down)."""

    x: float
    z: float
    rotation: int
    horizon: int


_FLOORPLAN = re.compile(r"FloorPlan([0-9]+)")


def scene_split(name: str) -> str:
    """Split of an iTHOR room by the protocol's (HOZ's) split files, from its name.

    Only a name that is exactly ``FloorPlan<N>`` with ``N`` an iTHOR room number (1-30, 201-230,
    301-330, 401-430) has one: ``N mod 100`` in 21, 23, ..., 29 is val, in 22, 24, ..., 30 test,
    else train. Any other name (``FloorPlan22_1``, ``FloorPlan_22``, ``MyKitchen``) raises
    ``ValueError``: such a scene needs a ``split`` of its own in the scene file.
    """
    m = _FLOORPLAN.fullmatch(name)
    n = int(m.group(1)) if m else -1
    if n < 0 or n // 100 * 100 not in ROOM_BASE.values() or not 1 <= n % 100 <= 30:
        raise ValueError(
            f"scene {name!r}: no split can be told from the name (only FloorPlan<N> "
            "with N an iTHOR room number, e.g. FloorPlan22, follows HOZ's split "
            "files); give the scene a 'split' of train, val or test in the scene file"
        )
    for split, ids in SPLITS.items():
        if n % 100 in ids:
            return split
    raise AssertionError(f"SPLITS cover 1-30, not {n % 100}")


# The bulky parts of a scene file (about 15k reachable cells and 5.5k objects for iTHOR) took
# jsonschema 1.5 s; they are checked by the plain-Python functions below, which accept a subset of
# what the schema accepts. Anything they reject is handed to jsonschema, whose verdict and message
# stand, so the schema stays the single definition of a valid file.
_OBJECT_SCHEMA = SCENE_SCHEMA["properties"]["scenes"]["items"]["properties"]["objects"]["items"]
_OBJECT_VEC3 = ("position", "rotation", "aabb_center", "aabb_size")
_OBJECT_BOOL = ("pickupable", "receptacle", "openable", "is_open")


_NUMBER = (int, float)  # JSON numbers; a bool is not one (type() is checked, not isinstance)


def _is_vec3(v: Any) -> bool:
    return (
        type(v) is list
        and len(v) == 3
        and type(v[0]) in _NUMBER
        and type(v[1]) in _NUMBER
        and type(v[2]) in _NUMBER
    )


def _reachable_surely_valid(cells: Any) -> bool:
    """True only if ``cells`` satisfies the schema of ``reachable`` (a non-empty list of
    [int, int]); False means "ask jsonschema"."""
    return (
        type(cells) is list
        and len(cells) >= 1
        and all(
            type(c) is list and len(c) == 2 and type(c[0]) is int and type(c[1]) is int
            for c in cells
        )
    )


def _objects_surely_valid(objects: Any) -> bool:
    """True only if every object satisfies the schema of an object; False means "ask jsonschema"."""
    if type(objects) is not list:
        return False
    required = _OBJECT_SCHEMA["required"]
    for o in objects:
        if type(o) is not dict:
            return False
        for k in required:
            if k not in o:
                return False
        if type(o["id"]) is not str or type(o["type"]) is not str or not o["type"]:
            return False
        for k in _OBJECT_VEC3:
            if k in o and not _is_vec3(o[k]):
                return False
        for k in _OBJECT_BOOL:
            if k in o and type(o[k]) is not bool:
                return False
        parents = o.get("parents", [])
        if type(parents) is not list:
            return False
        for q in parents:
            if type(q) is not str:
                return False
    return True


@lru_cache(maxsize=1)
def _validators() -> tuple[jsonschema.Draft202012Validator, jsonschema.Draft202012Validator]:
    """(validator of the whole schema, validator of it without the bulky arrays' items)."""
    light = copy.deepcopy(SCENE_SCHEMA)
    props = light["properties"]["scenes"]["items"]["properties"]
    props["reachable"] = {"type": "array"}
    props["objects"] = {"type": "array"}
    return (jsonschema.Draft202012Validator(SCENE_SCHEMA), jsonschema.Draft202012Validator(light))


def _raise_schema_error(doc: Any, where: str, exc: jsonschema.ValidationError) -> None:
    path = list(exc.absolute_path)
    scene = ""
    if len(path) >= 2 and path[0] == "scenes" and isinstance(path[1], int):
        try:
            name = doc["scenes"][path[1]].get("name")
        except (KeyError, IndexError, TypeError, AttributeError):
            name = None
        scene = f", scene {name!r}" if isinstance(name, str) and name else f", scene #{path[1]}"
    key = "/".join(str(p) for p in path) or "(top level)"
    raise ValueError(f"{where}{scene}: invalid scene data at key {key!r}: {exc.message}") from None


def _check_scene_contents(doc: dict, where: str) -> None:
    """What the schema cannot say: finite numbers, object ids unique within a scene and parents
    that are objects of the scene. The error names file, scene, object and key."""
    if not isfinite(doc["grid_size"]):
        raise ValueError(
            f"{where}: invalid scene data at key 'grid_size': {doc['grid_size']} is "
            "not a finite number"
        )
    for i, scene in enumerate(doc["scenes"]):
        name = scene["name"]
        objects = scene["objects"]
        ids = {o["id"] for o in objects}
        if len(ids) != len(objects):
            seen: set[str] = set()
            for j, o in enumerate(objects):
                if o["id"] in seen:
                    raise ValueError(
                        f"{where}, scene {name!r}: object {o['id']!r} at key "
                        f"'scenes/{i}/objects/{j}/id' has the id of an earlier "
                        "object; object ids must be unique within a scene"
                    )
                seen.add(o["id"])
        for j, o in enumerate(objects):
            for k in _OBJECT_VEC3:
                v = o.get(k)
                if v is not None and not (isfinite(v[0]) and isfinite(v[1]) and isfinite(v[2])):
                    raise ValueError(
                        f"{where}, scene {name!r}: object {o['id']!r} has a "
                        f"non-finite {k} {v} at key 'scenes/{i}/objects/{j}/{k}'"
                    )
            for q in o.get("parents", ()):
                if q not in ids:
                    raise ValueError(
                        f"{where}, scene {name!r}: object {o['id']!r} names a parent "
                        f"{q!r} that is not an object of the scene, at key "
                        f"'scenes/{i}/objects/{j}/parents'"
                    )


def validate_scene_file(doc: Any, where: str) -> None:
    """Check a scene document against ``SCENE_SCHEMA`` and for what the schema cannot say
    (non-finite numbers, duplicate object ids, parents that are not objects of the scene); the
    error names file, scene and key (and the object).

    The schema's verdict is the same as ``jsonschema.validate(doc, SCENE_SCHEMA)``, 30 to 70 times
    faster on the iTHOR file: the bulky arrays are checked in plain Python, and only a file that
    this quick check cannot pass is validated by jsonschema in full (for its verdict and message).
    """
    full, light = _validators()
    error = jsonschema.exceptions.best_match(light.iter_errors(doc))
    if error is None:
        for scene in doc["scenes"]:
            if not (
                _reachable_surely_valid(scene["reachable"])
                and _objects_surely_valid(scene["objects"])
            ):
                error = jsonschema.exceptions.best_match(full.iter_errors(doc))
                break
    if error is not None:
        _raise_schema_error(doc, where, error)
    _check_scene_contents(doc, where)


def _parse_scene(s: dict, grid_size: float, where: str) -> Scene:
    objects = tuple(
        ObjectInstance(
            id=o["id"],
            type=o["type"],
            position=tuple(o["position"]),
            aabb_center=tuple(o["aabb_center"]),
            aabb_size=tuple(o["aabb_size"]),
            rotation=tuple(o.get("rotation", (0.0, 0.0, 0.0))),
            parents=tuple(o.get("parents", ())),
            pickupable=o.get("pickupable", False),
            receptacle=o.get("receptacle", False),
            openable=o.get("openable", False),
            is_open=o.get("is_open", False),
        )
        for o in s["objects"]
    )
    poses = tuple(
        OpenablePose(
            p["object_type"],
            tuple(p["object_position"]),
            tuple(p["position"]),
            int(p["rotation"]),
            int(p["horizon"]),
        )
        for p in s.get("openable_poses", ())
    )
    if "split" in s:  # the file's own split wins over the name
        split = s["split"]
    else:
        try:
            split = scene_split(s["name"])
        except ValueError as exc:
            raise ValueError(f"{where}, {exc}") from None
    return Scene(
        name=s["name"],
        room_type=s["room_type"],
        split=split,
        reachable=np.asarray(s["reachable"], dtype=np.int64).reshape(-1, 2),
        objects=objects,
        grid_size=grid_size,
        openable_poses=poses,
    )


#: The scene file chosen by a ``scenes=FILE`` setting (:func:`use_scene_file`); None: none chosen.
_SCENE_FILE: Path | None = None
#: What ``scenes=`` accepts for "the data folder's own scene file".
DEFAULT_SCENES = (None, "", "ithor", "default")


def data_scene_file() -> Path:
    """The data folder's scene file: ``$LOAT_GRAPH_DATA/scenes/ithor.json.gz`` when the variable
    is set, else the package's committed iTHOR file."""
    return data_dir() / "scenes" / "ithor.json.gz"


def default_scene_file() -> Path:
    """The scene file every loader reads when given no path: the one chosen by the ``scenes=``
    setting of the running command (:func:`use_scene_file`), else :func:`data_scene_file`. The
    setting wins over ``LOAT_GRAPH_DATA``."""
    return _SCENE_FILE if _SCENE_FILE is not None else data_scene_file()


def chosen_scene_file() -> Path | None:
    """The file chosen by the running command's ``scenes=`` setting (None: none chosen); what a
    process that does not inherit this one's memory (a Ray actor) is given to choose again."""
    return _SCENE_FILE


def is_data_scene_file() -> bool:
    """True when loaders read the data folder's own scene file (the one its committed episode
    files were generated from)."""
    return _SCENE_FILE is None or _same_file(_SCENE_FILE, data_scene_file())


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def scene_file_setting(value: str | Path | None, key: str = "scenes") -> Path | None:
    """The scene file a ``scenes=`` setting names: None for ``ithor``/``default``/null (the data
    folder's file), else the path, which must exist (``FileNotFoundError`` naming the key)."""
    if value is None or (isinstance(value, str) and value.strip() in DEFAULT_SCENES):
        return None
    path = Path(value).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"{key}={value}: no such scene file; use {key}=ithor (the data folder's file, "
            f"{data_scene_file()}) or the path of a scene file (docs/scenes.md)"
        )
    return path


@contextmanager
def use_scene_file(path: str | Path | None) -> Iterator[Path]:
    """Within the block, loaders given no path read ``path`` (None: the data folder's file).

    The file is read and validated on entry, so a malformed one fails here with one error naming
    it. Processes forked inside the block inherit the choice. Yields the file in use.
    """
    global _SCENE_FILE
    chosen = None if path is None else Path(path)
    _load_file(str(chosen if chosen is not None else data_scene_file()))  # validate now
    before, _SCENE_FILE = _SCENE_FILE, chosen
    try:
        yield default_scene_file()
    finally:
        _SCENE_FILE = before


@lru_cache(maxsize=16)
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def scene_file_digest(path: str | Path | None = None) -> str:
    """sha256 (16 hex digits) of a scene file's bytes (default: :func:`default_scene_file`); keys
    generated episodes and is recorded by ``loat-build-graphs``."""
    p = Path(path or default_scene_file())
    st = p.stat()
    return _file_digest(str(p.resolve()), st.st_size, st.st_mtime_ns)


@lru_cache(maxsize=8)
def _load_file(path: str) -> tuple[Scene, ...]:
    doc = read_json(path)
    validate_scene_file(doc, path)
    dup = sorted(n for n, k in Counter(s["name"] for s in doc["scenes"]).items() if k > 1)
    if dup:
        raise ValueError(
            f"{path}: duplicate scene names {dup} at key 'scenes/*/name'; every "
            "scene needs a name of its own"
        )
    return tuple(_parse_scene(s, float(doc["grid_size"]), path) for s in doc["scenes"])


def clear_scene_cache() -> None:
    """Forget the scene files read by this process: the next load reads and validates again."""
    _load_file.cache_clear()


def load_scenes(
    path: str | Path | None = None,
    split: str | None = None,
    room_type: str | None = None,
    names: list[str] | None = None,
) -> list[Scene]:
    """Load scenes from a scene file (default: the committed iTHOR file), optionally filtered."""
    scenes = list(_load_file(str(path or default_scene_file())))
    if split is not None:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {sorted(SPLITS)}")
        scenes = [s for s in scenes if s.split == split]
    if room_type is not None:
        known = sorted({s.room_type for s in scenes})
        if room_type not in known:
            raise ValueError(f"unknown room type {room_type!r}; known: {known}")
        scenes = [s for s in scenes if s.room_type == room_type]
    if names is not None:
        by_name = {s.name: s for s in scenes}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ValueError(f"unknown scene(s) {missing}; e.g. {sorted(by_name)[:5]}")
        scenes = [by_name[n] for n in names]
    return scenes


def get_scene(name: str, path: str | Path | None = None) -> Scene:
    return load_scenes(path, names=[name])[0]


def vocabulary(path: str | Path | None = None) -> tuple[str, ...]:
    """Sorted object types over all scenes of a scene file (117 for iTHOR: its 118 metadata types
    less Floor, which prepare_ithor.py drops)."""
    return _vocabulary(_load_file(str(path or default_scene_file())))


@lru_cache(maxsize=8)
def _vocabulary(scenes: tuple[Scene, ...]) -> tuple[str, ...]:
    # Keyed by the loaded tuple (Scene hashes by identity): make_world asks once per scene.
    return tuple(sorted({o.type for s in scenes for o in s.objects}))


def check_category(name: str, known: tuple[str, ...] | list[str]) -> str:
    """Return ``name`` if known, else raise with the closest known names."""
    if name in known:
        return name
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise ValueError(f"unknown object category {name!r}{hint}")
