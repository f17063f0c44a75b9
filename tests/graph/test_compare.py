import numpy as np
from conftest import corridor_world

from loat_graph.graph import ZoneSettings, build_room_priors, build_zone_graph
from loat_graph.graph.compare import HozGraph, compare_prior


def _scene_and_world(world):
    return world.scene, world


def test_compare_recovers_a_permuted_copy() -> None:
    prior = build_room_priors(
        [
            build_zone_graph(
                *_scene_and_world(corridor_world()), ZoneSettings(n_zones=2, map_prior="full")
            )
        ]
    )["kitchen"]
    hoz = HozGraph(
        "kitchen",
        ("Fridge", "Sink", "Apple"),
        prior.features[[1, 0]][:, [1, 2, 0]].astype(float),
        prior.proximity.copy(),
    )
    r = compare_prior(prior, hoz, n_perm=10)
    assert r["match"] == [1, 0]
    assert np.isclose(r["node_corr"], 1.0) and np.isclose(r["class_corr"], 1.0)
    assert np.isclose(r["mean_edge_ours"], 2 / 9) and np.isclose(r["mean_edge_hoz"], 2 / 9)
