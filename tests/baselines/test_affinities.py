"""Affinity read-outs and the 'near the target' rule, with hand-checked values."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loat_graph.baselines.affinities import (
    footprint_distance,
    map_objects,
    module_affinities,
    near_target,
    policy_affinities,
    start_observation,
    table_affinity,
)
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import vocabulary
from tests.conftest import make_scene, obj


def test_footprint_distance_and_near():
    a = obj("Apple", 0.0, 0.0, size=0.2)  # footprint [-0.1, 0.1]^2
    b = obj("Bowl", 1.0, 0.0, size=0.2)  # 0.8 m gap in x
    c = obj("Fridge", 1.3, 1.7, size=0.6)  # gaps 0.9 in x and 1.3 in z: hypot = 1.581
    d = obj("Sink", 0.1, 0.1, size=0.4)  # overlaps
    assert footprint_distance(a, b) == pytest.approx(0.8)
    assert footprint_distance(a, c) == pytest.approx(np.hypot(0.9, 1.3))
    assert footprint_distance(a, d) == 0.0
    scene = make_scene([(0, 0)], [a, b, c, d])
    vocab = ("Apple", "Bowl", "Fridge", "Sink")
    assert near_target(scene, "Apple", vocab).tolist() == [False, True, False, True]
    assert near_target(scene, "Apple", vocab, radius=1.6).tolist() == [False, True, True, True]


def test_policy_readouts_agree_with_the_forward_pass():
    torch.manual_seed(0)
    policy = build_policy(PolicyConfig(affinity="loat", hidden=16, key_dim=16))
    graph, _ = SceneGraphs(use_prior=False).get("FloorPlan1")
    vocab = vocabulary()
    present = map_objects(graph)
    assert present.sum() == 19  # FloorPlan1's recorded landmarks (see test_zone_agents)
    obs = start_observation(graph, vocab.index("Apple"))
    out = policy_affinities(policy, obs, graph)
    g = out["gamma"]
    assert 0 < g < 1
    np.testing.assert_allclose(out["fused"], g * out["ga"] + (1 - g) * out["ea"], atol=1e-6)
    for a in (out["ea"], out["ga"], out["fused"]):
        assert a.sum() == pytest.approx(1.0, abs=1e-5) and (a[~present] == 0).all()
    a_e, a_g = module_affinities(policy, vocab.index("Apple"), present)
    np.testing.assert_allclose(a_g, out["ga"])
    np.testing.assert_allclose(
        a_g, table_affinity(policy.relevance[vocab.index("Apple")].numpy(), present)
    )
    assert a_g[vocab.index("Fridge")] == pytest.approx(0.5)
