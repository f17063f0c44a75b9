import dataclasses

import numpy as np
import pytest
from conftest import corridor_world

from loat_graph.graph import ZoneSettings, build_zone_graph, hoz_distance, proximity_weights
from loat_graph.sim.grid import POSES_PER_CELL
from loat_graph.sim.paths import distance_to_goals


def _scene_and_world(world):
    return world.scene, world


def test_corridor_two_zones_exact(world) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))
    assert (g.scene, g.room_type, g.split, g.n_zones, g.n_poses) == (
        "Corridor",
        "kitchen",
        "train",
        2,
        192,
    )
    # Left half (x <= 0.5 m) is zone 0, right half zone 1: 6 cells = 96 poses each.
    assert g.pose_zone.reshape(12, POSES_PER_CELL)[:, 0].tolist() == [0] * 6 + [1] * 6
    assert np.bincount(g.pose_zone).tolist() == [96, 96]
    assert g.recorded.tolist() == [False, True, True, False]
    assert g.features.dtype == np.float32
    assert np.array_equal(
        g.features, np.array([[0, 5 / 12, 1 / 4, 0], [0, 1 / 4, 5 / 12, 0]], dtype=np.float32)
    )
    assert np.array_equal(g.full_features[:, 0], np.array([1 / 12, 1 / 4], dtype=np.float32))
    assert np.allclose(g.centroid, [[0.25, 0.125], [1.0, 0.125]])
    # 8 of the 36 cell pairs across the cut are within 2 cells Manhattan.
    assert np.allclose(g.proximity, [[1, 2 / 9], [2 / 9, 1]])
    assert g.object_zone == {"Fridge": 0, "Sink": 1}
    assert g.settings["method"] == "position" and g.settings["format_version"] == 1


def test_anchor_is_the_most_typical_member_and_paths_match(world) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))
    obs = world.visibility.categories & g.recorded
    for k in range(2):
        members = g.members(k)
        d = hoz_distance(obs[members], g.features[k : k + 1])[:, 0]
        assert g.pose_zone[g.anchor_pose[k]] == k
        assert np.isclose(
            hoz_distance(obs[g.anchor_pose[k]][None], g.features[k : k + 1])[0, 0], d.min()
        )
    for j in range(2):
        goal = np.zeros(g.n_poses, dtype=bool)
        goal[g.anchor_pose[j]] = True
        dist = distance_to_goals(world.graph.next_pose, goal, count_done=False)
        assert g.path_length[:, j].tolist() == dist[g.anchor_pose].tolist()
    assert np.diag(g.path_length).tolist() == [0, 0]


def test_none_prior_anchor_is_nearest_centroid(world) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2, map_prior="none"))
    assert not g.features.any() and g.object_zone == {}
    # Centroid (0.25, 0.125): cells (0.25, 0) and (0.25, 0.25) tie; lowest pose id wins.
    assert [world.graph.pose(int(p)) for p in g.anchor_pose][0].__dict__ == {
        "x": 0.25,
        "z": 0.0,
        "rotation": 0,
        "horizon": 0,
    }


def test_deterministic_for_a_seed(world) -> None:
    for method in ("position", "hoz"):
        a = build_zone_graph(
            world.scene, world, ZoneSettings(n_zones=3, map_prior="full", method=method, seed=5)
        )
        b = build_zone_graph(
            world.scene, world, ZoneSettings(n_zones=3, map_prior="full", method=method, seed=5)
        )
        assert np.array_equal(a.pose_zone, b.pose_zone)
        assert np.array_equal(a.features, b.features)
        assert (np.bincount(a.pose_zone, minlength=3) > 0).all()


def test_hoz_method_clusters_views() -> None:
    g = build_zone_graph(
        *_scene_and_world(corridor_world()), ZoneSettings(n_zones=2, map_prior="full", method="hoz")
    )
    # Poses that see nothing form one zone; the other sees Fridge or Sink. Both centroids are
    # the corridor's centre, so the tie of the canonical order keeps the clustering's order.
    assert np.bincount(g.pose_zone).tolist() == [64, 128]
    assert not g.features[0].any()
    assert g.features[1].tolist() == [0.25, 0.5, 0.5, 0.0]


def test_bad_input_is_refused(world) -> None:
    with pytest.raises(ValueError, match="12 reachable cells for n_zones=13"):
        build_zone_graph(world.scene, world, ZoneSettings(n_zones=13))
    with pytest.raises(ValueError, match="only 4 distinct recorded views for n_zones=5"):
        build_zone_graph(
            world.scene, world, ZoneSettings(n_zones=5, map_prior="full", method="hoz")
        )
    with pytest.raises(ValueError, match="records nothing; use method='position'"):
        build_zone_graph(
            world.scene, world, ZoneSettings(n_zones=2, map_prior="none", method="hoz")
        )
    with pytest.raises(ValueError, match="unknown object category 'Sofa'"):
        build_zone_graph(world.scene, world, ZoneSettings(categories=["Sofa"]))
    with pytest.raises(ValueError, match="method='kmeans'"):
        ZoneSettings(method="kmeans")
    with pytest.raises(ValueError, match="n_zones=0"):
        ZoneSettings(n_zones=0)


@pytest.mark.parametrize("bad", [-0.5, 1.5, np.nan])
def test_features_outside_the_unit_interval_are_refused(world, bad) -> None:
    """Zone features are frequencies; the policy's encoder relies on f >= 0."""
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))
    for name in ("features", "full_features"):
        f = np.array(getattr(g, name))
        f[0, 0] = bad
        with pytest.raises(ValueError, match=f"{name} are frequencies"):
            dataclasses.replace(g, **{name: f})


def test_graph_is_read_only(world) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))
    with pytest.raises(ValueError, match="read-only"):
        g.features[0, 0] = 1.0


def test_proximity_weights_by_hand() -> None:
    pos = np.array([[0.0, 0.0], [0.25, 0.0], [1.0, 0.0]])
    counts = np.array([[2, 0, 0], [0, 1, 1]])  # zone 0: two poses at 0; zone 1: 0.25 and 1.0
    assert np.allclose(proximity_weights(pos, counts), [[1, 0.5], [0.5, 1]])


def test_build_zone_graph_refuses_wrong_types_and_mismatched_worlds() -> None:
    world = corridor_world()
    with pytest.raises(TypeError, match=r"got a World as scene; call build_zone_graph\(world"):
        build_zone_graph(world, 2, "landmarks")  # the old seven-argument form
    with pytest.raises(TypeError, match="settings must be a loat_graph.graph.zones.ZoneSettings"):
        build_zone_graph(world.scene, world, {"n_zones": 2})
    with pytest.raises(TypeError, match="world must be a loat_graph.sim.world.World, got Scene"):
        build_zone_graph(world.scene, world.scene, ZoneSettings(n_zones=2))
    other = corridor_world(name="Other")
    with pytest.raises(ValueError, match="not of scene"):
        build_zone_graph(other.scene, world, ZoneSettings(n_zones=2))
