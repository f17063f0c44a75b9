"""The unsolvable-share report on a few real test episodes."""

from __future__ import annotations

import numpy as np

from loat_graph.baselines.solvability import anchor_walks_see, solvability
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.sim.world import load_world, make_world
from tests.conftest import make_scene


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


def test_anchor_walks_by_hand_on_a_corridor(tmp_cache):
    """The corridor of tests/policy/test_zone_env.py: anchors at cells 0, 2 and 8, all facing
    +z. Walks between them pass cells 3-7 facing +z or -z only, and turn full circles at the
    anchors they reach (not where they start)."""
    from tests.policy.test_zone_env import ANCHORS, CELL_ZONE, CORRIDOR, pose_id, zone_graph

    world = make_world(make_scene(CORRIDOR, []), vocab=("Mug",))
    graph = zone_graph(world.scene, world.graph.cells, CELL_ZONE, ANCHORS)

    def sees(start: int, *poses: int) -> bool:
        goal = np.zeros(graph.n_poses, dtype=bool)
        goal[list(poses)] = True
        return anchor_walks_see(graph, world, start, goal)

    side = 2  # heading 90: facing +x, across the corridor
    assert not sees(pose_id(0), pose_id(4, side))  # no walk looks across the corridor at cell 4
    assert sees(pose_id(0), pose_id(8, side))  # the full circle at zone 2's anchor does
    assert sees(pose_id(0), pose_id(5, 4))  # walking back from cell 8 to cell 2 faces -z
    assert sees(pose_id(4, side), pose_id(4, side))  # seen where the walks start
    assert not sees(pose_id(4), pose_id(4, side))  # no full circle where the walks start
    assert not sees(pose_id(11), pose_id(10, side))  # cell 10 is only walked through
