import gzip
import json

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
    assert scene_split("FloorPlan220") == "train"
    assert [s.name for s in load_scenes(split="val", room_type="bedroom")] == [
        "FloorPlan321", "FloorPlan323", "FloorPlan325", "FloorPlan327", "FloorPlan329"]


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
