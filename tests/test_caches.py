"""Disk caches (room priors, visibility tables): keyed by a digest of their inputs and validated
on read; a stale, unreadable, incomplete, misshapen or altered file is rebuilt with one warning,
never used and never a traceback. Every test runs on a temporary ``LOAT_GRAPH_CACHE``."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest

import loat_graph
import loat_graph.policy.graphs as graphs_mod
from loat_graph.graph import ZoneSettings
from loat_graph.graph.prior import _priors_checksum, load_priors, priors_cache_key
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.sim.grid import build_pose_graph
from loat_graph.sim.visibility import DetectorConfig, _checksum, load_visibility
from loat_graph.sim.world import make_world
from tests.conftest import make_scene, obj
from tests.graph.conftest import VOCAB, corridor_scene

# --- room priors (SceneGraphs.priors) ---


class Scenes:
    """The training scenes SceneGraphs sees (in place of the iTHOR file), and a count of builds."""

    def __init__(self, monkeypatch) -> None:
        self.scenes = [corridor_scene("Corridor"), corridor_scene("Mirror", mirror=True)]
        self.builds = 0
        real_build = graphs_mod.build_room_priors

        def build(graphs):
            self.builds += 1
            return real_build(graphs)

        monkeypatch.setattr(
            graphs_mod,
            "load_scenes",
            lambda split=None: [s for s in self.scenes if split is None or s.split == split],
        )
        monkeypatch.setattr(
            graphs_mod,
            "load_world",
            lambda name, det=None: make_world(
                next(s for s in self.scenes if s.name == name), det, vocab=VOCAB
            ),
        )
        monkeypatch.setattr(graphs_mod, "build_room_priors", build)

    def priors(self, **settings) -> dict:
        return SceneGraphs(ZoneSettings(n_zones=2, **settings)).priors()


@pytest.fixture
def scenes(tmp_cache, monkeypatch) -> Scenes:
    return Scenes(monkeypatch)


def _prior_file(tmp_cache):
    (path,) = (tmp_cache / "priors").glob("priors-*.json")
    return path


def _rewrite(path, change, fix_checksum: bool = True) -> None:
    doc = json.loads(path.read_text())
    change(doc)
    if fix_checksum:  # what the checks behind the checksum must catch on their own
        doc["sha256"] = _priors_checksum(doc["priors"])
    path.write_text(json.dumps(doc))


def _rebuilt(scenes: Scenes, caplog, reason: str) -> dict:
    """Priors read again: rebuilt once, with one warning that names the reason."""
    before = scenes.builds
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="loat_graph.policy.graphs"):
        priors = scenes.priors()
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert scenes.builds == before + 1
    assert len(warnings) == 1 and "stale or damaged" in warnings[0] and reason in warnings[0]
    return priors


def test_priors_are_cached_and_read_back(scenes, tmp_cache):
    first = scenes.priors()
    assert scenes.builds == 1 and list(first) == ["kitchen"]
    again = scenes.priors()
    assert scenes.builds == 1
    assert np.array_equal(again["kitchen"].features, first["kitchen"].features)
    doc = json.loads(_prior_file(tmp_cache).read_text())
    assert len(doc["key"]) == 64 and doc["sha256"] == _priors_checksum(doc["priors"])


def test_changed_scene_data_or_settings_build_new_priors(scenes, tmp_cache):
    first = scenes.priors()["kitchen"]
    scenes.scenes[1] = dataclasses.replace(  # the Apple taken away
        scenes.scenes[1], objects=scenes.scenes[1].objects[:2]
    )
    changed = scenes.priors()["kitchen"]
    assert scenes.builds == 2  # the old file is not reused
    assert not np.array_equal(changed.features, first.features)
    scenes.priors(seed=1)
    assert scenes.builds == 3 and len(list((tmp_cache / "priors").glob("*.json"))) == 3


def test_cache_key_covers_every_input(monkeypatch):
    base = [corridor_scene("Corridor"), corridor_scene("Mirror", mirror=True)]
    s, d = ZoneSettings(n_zones=2), DetectorConfig()
    key = priors_cache_key(base, VOCAB, s, d)
    assert key == priors_cache_key(list(base), tuple(VOCAB), ZoneSettings(n_zones=2), d)
    mug = obj("Mug", 0.0, 0.5)
    variants = [
        priors_cache_key(
            [base[0], dataclasses.replace(base[1], objects=(*base[1].objects, mug))], VOCAB, s, d
        ),
        priors_cache_key([base[0], dataclasses.replace(base[1], room_type="bedroom")], VOCAB, s, d),
        priors_cache_key(base[:1], VOCAB, s, d),
        priors_cache_key(base, (*VOCAB, "Mug"), s, d),
        priors_cache_key(base, VOCAB, ZoneSettings(n_zones=3), d),
        priors_cache_key(base, VOCAB, s, DetectorConfig(max_distance=1.0)),
    ]
    monkeypatch.setattr(loat_graph, "__version__", "0.0.0+other")
    variants.append(priors_cache_key(base, VOCAB, s, d))
    assert len({key, *variants}) == len(variants) + 1


def test_stale_file_copied_under_the_key_is_rebuilt(scenes, tmp_cache, caplog):
    scenes.priors()
    path = _prior_file(tmp_cache)
    _rewrite(path, lambda doc: doc.update(key="0" * 64))
    _rebuilt(scenes, caplog, "built from other inputs")


@pytest.mark.parametrize("missing", ["features", "assignment", "priors", "sha256"])
def test_missing_key_is_rebuilt_not_a_key_error(scenes, tmp_cache, caplog, missing):
    first = scenes.priors()
    path = _prior_file(tmp_cache)
    if missing == "sha256":
        _rewrite(path, lambda doc: doc.pop("sha256"), fix_checksum=False)
        reason = "checksum mismatch"
    elif missing == "priors":
        _rewrite(path, lambda doc: doc.pop("priors"), fix_checksum=False)
        reason = "without a 'priors' object"
    else:
        _rewrite(path, lambda doc: doc["priors"]["kitchen"].pop(missing))
        reason = f"room prior 'kitchen' has no '{missing}'"
    again = _rebuilt(scenes, caplog, reason)
    assert np.array_equal(again["kitchen"].features, first["kitchen"].features)
    scenes.priors()  # the rebuilt file is whole again
    assert scenes.builds == 2


@pytest.mark.parametrize(
    "change,reason",
    [
        (
            lambda p: p.update(features=p["features"][:1]),
            "proximity has shape (2, 2), expected (1, 1)",
        ),
        (lambda p: p.update(share=[0.5, 0.25, 0.25]), "share has shape (3,), expected (2,)"),
        (
            lambda p: p.update(features=[[0.0, 0.0, 0.0]] * 2),
            "features has shape (2, 3), expected (2, 4)",
        ),
        (lambda p: p.update(proximity="near"), "proximity is not an array of numbers"),
        (
            lambda p: p.update(assignment={"Corridor": [0, 0], "Mirror": [1, 0]}),
            "not a permutation",
        ),
    ],
    ids=["fewer zones", "share", "vocab", "not an array", "assignment"],
)
def test_wrong_shape_is_rebuilt(scenes, tmp_cache, caplog, change, reason):
    scenes.priors()
    path = _prior_file(tmp_cache)
    _rewrite(path, lambda doc: change(doc["priors"]["kitchen"]))
    _rebuilt(scenes, caplog, reason)


def test_priors_of_another_zone_count_are_refused(scenes, tmp_cache):
    scenes.priors()
    with pytest.raises(ValueError, match="room prior 'kitchen': 2 zones, expected 3"):
        load_priors(_prior_file(tmp_cache), n_zones=3)


def test_zeroed_content_is_detected_by_the_checksum(scenes, tmp_cache, caplog):
    first = scenes.priors()
    path = _prior_file(tmp_cache)
    _rewrite(
        path,
        lambda doc: doc["priors"]["kitchen"].update(
            features=np.zeros_like(first["kitchen"].features).tolist()
        ),
        fix_checksum=False,
    )
    again = _rebuilt(scenes, caplog, "checksum mismatch")
    assert np.array_equal(again["kitchen"].features, first["kitchen"].features)


def test_unreadable_file_is_rebuilt(scenes, tmp_cache, caplog):
    scenes.priors()
    _prior_file(tmp_cache).write_bytes(b"\x00garbage")
    _rebuilt(scenes, caplog, "not valid JSON")


# --- visibility tables (sim/visibility.py) ---

LINE = [(0, z) for z in range(12)]
VIS_VOCAB = ("Cup", "Mug")


def _vis_scene(mug_z: float = 1.5):
    return make_scene(LINE, [obj("Mug", 0.0, mug_z, y=1.2, size=0.1), obj("Cup", 0.0, 0.5)])


def _vis(scene, caplog):
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="loat_graph.sim.visibility"):
        table = load_visibility(scene, build_pose_graph(scene), VIS_VOCAB, DetectorConfig())
    return table, [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]


def _rewrite_npz(path, **arrays) -> None:
    with np.load(path) as z:
        doc = {k: z[k] for k in z.files}
    doc.update(arrays)
    with open(path, "wb") as f:
        np.savez_compressed(f, **{k: v for k, v in doc.items() if v is not None})


def test_visibility_stale_inputs_get_their_own_file(tmp_cache, caplog):
    good, warned = _vis(_vis_scene(), caplog)
    moved, warned2 = _vis(_vis_scene(mug_z=2.75), caplog)
    assert not warned and not warned2
    assert not np.array_equal(good.instances, moved.instances)
    assert len(list((tmp_cache / "visibility").glob("*.npz"))) == 2


@pytest.mark.parametrize("member", ["sha256", "instances", "key"])
def test_visibility_missing_member_is_rebuilt(tmp_cache, caplog, member):
    good, _ = _vis(_vis_scene(), caplog)
    (path,) = (tmp_cache / "visibility").glob("*.npz")
    _rewrite_npz(path, **{member: None})
    again, warned = _vis(_vis_scene(), caplog)
    assert len(warned) == 1 and "corrupt" in warned[0] and "rebuilding" in warned[0]
    assert np.array_equal(again.instances, good.instances)


def test_visibility_wrong_shape_is_rebuilt_even_with_a_matching_checksum(tmp_cache, caplog):
    good, _ = _vis(_vis_scene(), caplog)
    (path,) = (tmp_cache / "visibility").glob("*.npz")
    with np.load(path) as z:
        longer, cats = np.r_[z["instances"], np.uint8(0)], z["categories"]
    _rewrite_npz(path, instances=longer, sha256=np.array(_checksum(path.stem, longer, cats)))
    again, warned = _vis(_vis_scene(), caplog)
    assert len(warned) == 1 and "expected uint8" in warned[0]
    assert np.array_equal(again.instances, good.instances)


@pytest.mark.parametrize("member", ["instances", "categories"])
def test_visibility_zeroed_bits_are_detected_by_the_checksum(tmp_cache, caplog, member):
    good, _ = _vis(_vis_scene(), caplog)
    (path,) = (tmp_cache / "visibility").glob("*.npz")
    with np.load(path) as z:
        zeroed = np.zeros_like(z[member])
        assert z[member].any()
    _rewrite_npz(path, **{member: zeroed})  # right shape and dtype, stored checksum kept
    again, warned = _vis(_vis_scene(), caplog)
    assert len(warned) == 1 and "checksum mismatch" in warned[0]
    assert np.array_equal(again.instances, good.instances)
    assert np.array_equal(again.categories, good.categories)
    assert not _vis(_vis_scene(), caplog)[1]  # the rebuilt file is whole again
