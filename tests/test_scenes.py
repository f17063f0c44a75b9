import copy
import functools
import gzip
import json
import re

import pytest

from loat_graph.scenes import (
    SPLITS,
    check_category,
    default_scene_file,
    load_scenes,
    scene_split,
    vocabulary,
)
from loat_graph.suites import load_suite


def test_committed_file_has_the_120_ithor_rooms():
    scenes = load_scenes()
    assert len(scenes) == 120
    assert {s.room_type for s in scenes} == {"kitchen", "living_room", "bedroom", "bathroom"}
    assert [len(load_scenes(split=sp)) for sp in SPLITS] == [80, 20, 20]
    assert len(vocabulary()) == 117  # 118 types of the metadata minus Floor
    fp1 = load_scenes(names=["FloorPlan1"])[0]
    assert fp1.room_type == "kitchen" and fp1.split == "train"
    assert len(fp1.reachable) == 129


def test_splits_follow_hoz():
    assert scene_split("FloorPlan22") == "test" and scene_split("FloorPlan421") == "val"
    assert scene_split("FloorPlan220") == "train" and scene_split("FloorPlan301") == "train"
    assert [s.name for s in load_scenes(split="val", room_type="bedroom")] == [
        "FloorPlan321",
        "FloorPlan323",
        "FloorPlan325",
        "FloorPlan327",
        "FloorPlan329",
    ]


def test_parents_are_real_receptacles_only():
    for s in load_scenes():
        for o in s.objects:
            if not o.pickupable:
                assert o.parents == ()
            assert not any(p.startswith("Floor|") for p in o.parents)


def test_suites_are_in_the_vocabulary():
    vocab = vocabulary()
    for name in ("hoz22", "small"):
        suite = load_suite(name)
        assert all(t in vocab for t in suite.targets)
    small = load_suite("small")
    assert len(small.targets) == 62 and len(small.unseen) == 12
    assert "Apple" not in small.targets_for("val") and "Apple" in small.targets_for("test")


def test_unknown_category_suggests_names():
    with pytest.raises(ValueError, match="did you mean CoffeeMachine"):
        check_category("CofeeMachine", vocabulary())


def test_malformed_scene_file_names_file_scene_and_key(tmp_path):
    with gzip.open(default_scene_file(), "rt") as f:
        doc = json.load(f)
    doc["scenes"] = doc["scenes"][:3]
    del doc["scenes"][2]["objects"][5]["aabb_size"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"bad\.json, scene 'FloorPlan3'.*objects/5"):
        load_scenes(bad)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ValueError, match="broken.json: not valid JSON"):
        load_scenes(broken)
    with pytest.raises(FileNotFoundError):
        load_scenes(tmp_path / "missing.json")


def test_unknown_split_and_scene():
    with pytest.raises(ValueError, match="unknown split"):
        load_scenes(split="dev")
    with pytest.raises(ValueError, match="unknown scene"):
        load_scenes(names=["FloorPlan999"])


@functools.lru_cache(maxsize=1)
def _committed_doc() -> dict:
    with gzip.open(default_scene_file(), "rt") as f:
        return json.load(f)


def _small_doc(n_scenes: int = 2) -> dict:
    """A fresh copy of the committed file cut to its first scenes."""
    doc = dict(_committed_doc())
    doc["scenes"] = copy.deepcopy(doc["scenes"][:n_scenes])
    return doc


def _set(doc: dict, path: str, value) -> None:
    """Set (or, with value DELETE, delete) the item at a slash-separated path."""
    *head, last = [int(k) if k.isdigit() else k for k in path.split("/")]
    node = doc
    for k in head:
        node = node[k]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value


DELETE = object()
# (path, value): edits of a valid document, valid and not, around what the quick checks look at.
EDITS = [
    ("scenes/1/reachable/3", [1, "2"]),
    ("scenes/1/reachable/3", [1, True]),
    ("scenes/1/reachable/3", [1, 2, 3]),
    ("scenes/1/reachable/3", [1.0, 2.0]),
    ("scenes/1/reachable/3", [1.5, 2]),
    ("scenes/1/reachable/3", (1, 2)),
    ("scenes/1/reachable", []),
    ("scenes/1/reachable", "cells"),
    ("scenes/1/objects/4/aabb_center", [0, 1]),
    ("scenes/1/objects/4/aabb_center", [0, 1, "2"]),
    ("scenes/1/objects/4/position", [0, 1, False]),
    ("scenes/1/objects/4/rotation", DELETE),
    ("scenes/1/objects/4/rotation", [0, 0]),
    ("scenes/1/objects/4/id", DELETE),
    ("scenes/1/objects/4/id", 7),
    ("scenes/1/objects/4/type", ""),
    ("scenes/1/objects/4/parents", ["Sink|1", 2]),
    ("scenes/1/objects/4/parents", "Sink|1"),
    ("scenes/1/objects/4/parents", ()),
    ("scenes/1/objects/4/position", (0, 1, 2)),
    ("scenes/1/objects/4/position", [0, 1.5, None]),
    ("scenes/1/objects/4/parents", DELETE),
    ("scenes/1/objects/4/is_open", 0),
    ("scenes/1/objects/4/pickupable", DELETE),
    ("scenes/1/objects/4/colour", "red"),
    ("scenes/1/objects/4", []),
    ("scenes/1/objects", {}),
    ("scenes/0/name", ""),
    ("scenes/0/split", "dev"),
    ("scenes/0/reachable", DELETE),
    ("scenes/0/openable_poses/0/horizon", DELETE),
    ("grid_size", 0),
    ("version", 2),
]


@pytest.mark.parametrize("path,value", EDITS, ids=[f"{p}={v!r}"[:60] for p, v in EDITS])
def test_quick_validation_has_the_schema_verdict(tmp_path, path, value):
    import jsonschema

    from loat_graph.scenes import SCENE_SCHEMA, validate_scene_file

    doc = _small_doc()
    _set(doc, path, value)
    schema_ok = jsonschema.Draft202012Validator(SCENE_SCHEMA).is_valid(doc)
    try:
        validate_scene_file(doc, "my.json")
        ours_ok = True
    except ValueError as exc:
        ours_ok = False
        scene = (
            ""
            if path in ("grid_size", "version")
            else ", scene " + ("#0" if path == "scenes/0/name" else "'FloorPlan")
        )
        assert str(exc).startswith(f"my.json{scene}")
        assert f"at key '{path.rsplit('/', 1)[0]}" in str(exc)
    assert ours_ok == schema_ok


def test_committed_file_takes_the_quick_path():
    from loat_graph.scenes import (
        _OBJECT_BOOL,
        _OBJECT_SCHEMA,
        _OBJECT_VEC3,
        _objects_surely_valid,
        _reachable_surely_valid,
    )

    # A property added to the schema must be added to the quick check too.
    assert set(_OBJECT_SCHEMA["properties"]) == {
        "id",
        "type",
        "parents",
        *_OBJECT_VEC3,
        *_OBJECT_BOOL,
    }
    doc = _committed_doc()
    assert all(
        _reachable_surely_valid(s["reachable"]) and _objects_surely_valid(s["objects"])
        for s in doc["scenes"]
    )


def test_bad_reachable_cell_names_file_scene_and_key(tmp_path):
    doc = _small_doc(3)
    doc["scenes"][2]["reachable"][7] = [3, "x"]
    bad = tmp_path / "cells.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(
        ValueError, match=r"cells\.json, scene 'FloorPlan3'.*'scenes/2/reachable/7/1'"
    ):
        load_scenes(bad)


def test_duplicate_scene_names_are_refused(tmp_path):
    doc = _small_doc(3)
    doc["scenes"][2]["name"] = doc["scenes"][0]["name"]
    dup = tmp_path / "dup.json"
    dup.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"dup\.json: duplicate scene names \['FloorPlan1'\]"):
        load_scenes(dup)


def test_a_users_scene_file_loads_with_its_own_vocabulary(tmp_path):
    doc = _small_doc(1)
    doc["scenes"][0]["name"] = "MyKitchen"
    doc["scenes"][0]["split"] = "train"
    doc["scenes"][0]["objects"][0]["type"] = "Spork"
    doc["scenes"][0]["reachable"][0] = [float(c) for c in doc["scenes"][0]["reachable"][0]]
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps(doc))
    (scene,) = load_scenes(mine)
    assert scene.name == "MyKitchen" and scene.split == "train" and scene.reachable.dtype == "int64"
    assert "Spork" in vocabulary(mine) and "Spork" not in vocabulary()


# --- Splits are never guessed; contents the schema cannot check (issue 11) ---

UNPARSED = [
    "FloorPlan22_1",
    "FloorPlan22_0",
    "FloorPlan_22",
    "FloorPlan1_000",
    "FloorPlan22a",
    " FloorPlan22",
    "FloorPlan",
    "floorplan22",
    "FloorPlan\uff12\uff12",
    "MyKitchen",
    "FloorPlan50",
    "FloorPlan231",
    "FloorPlan500",
    "FloorPlan0",
    "FloorPlan100",
]


@pytest.mark.parametrize("name", UNPARSED)
def test_scene_split_refuses_names_it_cannot_parse(name):
    with pytest.raises(ValueError, match=f"scene {re.escape(repr(name))}: no split can be told"):
        scene_split(name)


def test_a_scene_files_own_split_wins_and_a_name_is_never_guessed(tmp_path):
    doc = _small_doc(3)
    doc["scenes"][0]["name"], doc["scenes"][0]["split"] = "FloorPlan22_1", "test"
    doc["scenes"][1]["split"] = "val"  # FloorPlan2 would be train by its name
    own = tmp_path / "own.json"
    own.write_text(json.dumps(doc))
    assert [s.split for s in load_scenes(own)] == ["test", "val", "train"]
    del doc["scenes"][0]["split"]
    guessed = tmp_path / "guessed.json"
    guessed.write_text(json.dumps(doc))
    with pytest.raises(
        ValueError,
        match=r"guessed\.json, scene 'FloorPlan22_1': no split can be "
        r"told from the name .* give the scene a 'split'",
    ):
        load_scenes(guessed)


def _refused(tmp_path, doc: dict, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))  # NaN and Infinity are written as JSON's extension tokens
    with pytest.raises(ValueError, match=r"bad\.json" + match) as info:
        load_scenes(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "key,value",
    [
        ("position", [0.0, float("nan"), 1.0]),
        ("aabb_center", [float("inf"), 0.0, 0.0]),
        ("aabb_size", [0.1, 0.1, float("-inf")]),
        ("rotation", [0.0, float("nan"), 0.0]),
    ],
)
def test_non_finite_numbers_are_refused_naming_scene_and_object(tmp_path, key, value):
    doc = _small_doc(2)
    doc["scenes"][1]["objects"][4][key] = value
    oid = doc["scenes"][1]["objects"][4]["id"]
    _refused(
        tmp_path,
        doc,
        rf", scene 'FloorPlan2': object {re.escape(repr(oid))} has a "
        rf"non-finite {key} .* at key 'scenes/1/objects/4/{key}'",
    )


def test_non_finite_grid_size_is_refused(tmp_path):
    doc = _small_doc(1)
    doc["grid_size"] = float("inf")
    _refused(tmp_path, doc, r": invalid scene data at key 'grid_size': inf is not a finite number")


def test_duplicate_object_ids_are_refused(tmp_path):
    doc = _small_doc(2)
    objects = doc["scenes"][1]["objects"]
    objects[7]["id"] = objects[2]["id"]
    _refused(
        tmp_path,
        doc,
        rf", scene 'FloorPlan2': object {re.escape(repr(objects[2]['id']))} "
        r"at key 'scenes/1/objects/7/id' has the id of an earlier object",
    )


def test_dangling_parents_are_refused(tmp_path):
    doc = _small_doc(2)
    child = next(j for j, o in enumerate(doc["scenes"][1]["objects"]) if o.get("parents"))
    doc["scenes"][1]["objects"][child]["parents"] = ["Nowhere|1"]
    oid = doc["scenes"][1]["objects"][child]["id"]
    _refused(
        tmp_path,
        doc,
        rf", scene 'FloorPlan2': object {re.escape(repr(oid))} names a parent "
        rf"'Nowhere\|1' that is not an object of the scene, at key "
        rf"'scenes/1/objects/{child}/parents'",
    )
