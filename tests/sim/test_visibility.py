import numpy as np
import pytest

from loat_graph.scenes import Pose
from loat_graph.sim.grid import build_pose_graph
from loat_graph.sim.visibility import (
    DetectorConfig,
    hidden_instances,
    load_visibility,
    visibility_at,
)
from loat_graph.sim.world import make_world
from tests.conftest import make_scene, obj

LINE = [(0, z) for z in range(12)]  # a corridor along +z, 0.25 m cells


def vis(scene, pose: Pose, cfg: DetectorConfig | None = None):
    return visibility_at(
        scene,
        np.array([[pose.x, pose.z]]),
        cfg or DetectorConfig(),
        rotations=[pose.rotation],
        horizons=(pose.horizon,),
    )[0, 0, 0]


def test_distance_and_field_of_view():
    mug = obj("Mug", 0.0, 1.5, y=1.2, size=0.1)  # footprint edge 1.45 m from the origin
    scene = make_scene(LINE, [mug])
    assert vis(scene, Pose(0.0, 0.0, 0, 0))[0]  # ahead, 1.45 m
    assert not vis(scene, Pose(0.0, 0.0, 180, 0))[0]  # behind
    assert vis(scene, Pose(0.0, 0.0, 45, 0))[0]  # 45 deg off: on the edge of the 90-deg FOV
    assert not vis(scene, Pose(0.0, 0.0, 90, 0))[0]
    far = make_scene(LINE, [obj("Mug", 0.0, 1.7, y=1.2, size=0.1)])
    assert not vis(far, Pose(0.0, 0.0, 0, 0))[0]  # 1.65 m > 1.5 m
    assert vis(scene, Pose(0.0, 0.0, 0, 0), DetectorConfig(max_distance=1.5))[0]


def test_vertical_field_of_view_depends_on_horizon():
    low = make_scene(LINE, [obj("Apple", 0.0, 0.5, y=0.05, size=0.05)])  # on the floor, 0.5 m ahead
    assert not vis(low, Pose(0.0, 0.0, 0, 0))[0]  # about 71 deg below the horizon
    assert vis(low, Pose(0.0, 0.0, 0, 30))[0]  # looking down 30: the FOV reaches 75 deg down
    assert not vis(low, Pose(0.0, 0.0, 0, 30), DetectorConfig(vfov=60))[0]


def test_closed_hiding_containers_hide_but_toilets_do_not():
    fridge = obj("Fridge", 0.0, 1.0, size=0.6, openable=True, is_open=False, id="Fridge|1")
    egg = obj("Egg", 0.0, 1.0, y=1.0, size=0.05, pickupable=True, parents=("Fridge|1",))
    toilet = obj("Toilet", 0.5, 1.0, y=0.4, size=0.5, openable=True, is_open=False, id="Toilet|1")
    soap = obj("SoapBar", 0.5, 1.0, y=0.7, size=0.05, pickupable=True, parents=("Toilet|1",))
    scene = make_scene(LINE, [fridge, egg, toilet, soap])
    assert hidden_instances(scene).tolist() == [False, True, False, False]
    assert vis(scene, Pose(0.0, 0.0, 0, 0)).tolist() == [True, False, True, True]
    opened = make_scene(LINE, [obj("Fridge", 0.0, 1.0, size=0.6, is_open=True, id="Fridge|1"), egg])
    assert not hidden_instances(opened).any()


def test_occlusion_option_blocks_rays_through_tall_furniture():
    wall = obj("Fridge", 0.0, 1.0, y=1.0, size=0.3)  # tall: top at 1.15 m
    wall = type(wall)(**{**wall.__dict__, "aabb_size": (0.8, 2.0, 0.3)})
    mug = obj("Mug", 0.0, 1.4, y=0.9, size=0.1)
    scene = make_scene(LINE, [wall, mug])
    pose = Pose(0.0, 0.0, 0, 0)
    assert vis(scene, pose)[1]
    occluded = vis(scene, pose, DetectorConfig(occlusion=True))
    assert occluded[0] and not occluded[1]


def test_table_matches_direct_computation_and_cache_is_rebuilt_when_corrupt(tmp_cache):
    scene = make_scene(LINE, [obj("Mug", 0.0, 1.5, y=1.2, size=0.1), obj("Cup", 0.0, 0.5)])
    vocab = ("Cup", "Mug")
    w = make_world(scene, vocab=vocab)
    g = build_pose_graph(scene)
    for pid in (0, 5, 17, 100):
        p = g.pose(pid)
        assert (w.visibility.instances[pid] == vis(scene, p)).all()
    files = list((tmp_cache / "visibility").glob("*.npz"))
    assert len(files) == 1
    files[0].write_bytes(b"garbage")
    again = load_visibility(scene, g, vocab, DetectorConfig())
    assert (again.instances == w.visibility.instances).all()
    assert (again.categories == w.visibility.categories).all()
    key_changed = load_visibility(scene, g, vocab, DetectorConfig(max_distance=1.0))
    assert key_changed.instances.sum() < w.visibility.instances.sum()
    assert len(list((tmp_cache / "visibility").glob("*.npz"))) == 2


def _rewrite(path, **arrays):
    """Rewrite a cache file as a valid zip holding ``arrays`` (the original ones by default)."""
    with np.load(path) as z:
        doc = {k: z[k] for k in z.files}
    doc.update(arrays)
    doc = {k: v for k, v in doc.items() if v is not None}
    with open(path, "wb") as f:
        np.savez_compressed(f, **doc)


@pytest.mark.parametrize("corruption", ["truncated", "key", "old_layout", "bad_member", "garbage"])
def test_corrupt_cache_is_detected_and_rebuilt_never_used(tmp_cache, caplog, corruption):
    scene = make_scene(LINE, [obj("Mug", 0.0, 1.5, y=1.2, size=0.1), obj("Cup", 0.0, 0.5)])
    vocab = ("Cup", "Mug")
    g = build_pose_graph(scene)
    good = load_visibility(scene, g, vocab, DetectorConfig())
    (path,) = (tmp_cache / "visibility").glob("*.npz")
    with np.load(path) as z:
        packed, key = z["instances"], str(z["key"])
    if corruption == "truncated":  # a valid zip whose array lost its tail: would unpack as zeros
        _rewrite(path, instances=packed[: len(packed) // 2])
    elif corruption == "key":  # e.g. a file copied over from another scene or detector
        _rewrite(path, key=np.array(key.replace("Tiny1", "Tiny2")))
    elif corruption == "old_layout":  # CACHE_VERSION 1 had no categories
        _rewrite(path, categories=None)
    elif corruption == "bad_member":
        _rewrite(path, instances=np.array(["not", "bits"]))
    else:
        path.write_bytes(path.read_bytes()[:-40])  # a cut-off zip
    caplog.clear()
    again = load_visibility(scene, g, vocab, DetectorConfig())
    assert "corrupt" in caplog.text and "rebuilding" in caplog.text
    assert (again.instances == good.instances).all()
    assert (again.categories == good.categories).all()
    caplog.clear()
    load_visibility(scene, g, vocab, DetectorConfig())  # the rebuilt file is whole again
    assert "corrupt" not in caplog.text


def test_category_table_is_the_or_over_instances():
    from loat_graph.sim.visibility import _category_matrix

    scene = make_scene(LINE, [obj("Mug", 0.0, 1.0), obj("Cup", 0.0, 2.0), obj("Mug", 0.0, 2.5)])
    inst = np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0], [0, 0, 0]], dtype=bool)
    cats = _category_matrix(scene, inst, ("Apple", "Cup", "Mug"))
    assert cats.tolist() == [
        [False, False, True],
        [False, False, True],
        [False, True, False],
        [False, False, False],
    ]


def test_object_type_outside_the_vocabulary_is_refused(tmp_cache):
    scene = make_scene(LINE, [obj("Mug", 0.0, 1.0), obj("Spork", 0.0, 2.0)], name="Mine1")
    with pytest.raises(ValueError, match=r"scene Mine1: object .* type 'Spork' outside the vocab"):
        make_world(scene, vocab=("Mug",))
