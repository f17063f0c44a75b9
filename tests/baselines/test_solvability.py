"""The unsolvable-share report on a few real test episodes."""

from __future__ import annotations

import numpy as np

from loat_graph.baselines.solvability import anchor_walks_see, solvability
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.sim.world import load_world


def test_anchor_walks_see_what_an_anchor_sees():
    world = load_world("FloorPlan1")
    graph, _ = SceneGraphs(use_prior=False).get("FloorPlan1")
    start = int(graph.anchor_pose[0])
    goal = np.zeros(graph.n_poses, dtype=bool)
    assert not anchor_walks_see(graph, world, start, goal)
    goal[graph.anchor_pose[3]] = True
    assert anchor_walks_see(graph, world, start, goal)


def test_report_counts(small_test_episodes):
    eps = small_test_episodes[::200][:5]
    rep = solvability(eps, explore_steps=400)
    assert rep["n"] == 5 and sum(r["n"] for r in rep["per_room"].values()) == 5
    assert 0 <= rep["explorer_never_sees"] <= rep["oracle_fails"] <= 5
    assert rep["oracle_fails_share"] == rep["oracle_fails"] / 5
    assert len(rep["oracle_failed_ids"]) == rep["oracle_fails"]
