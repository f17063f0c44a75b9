import math

import numpy as np
import pytest

from loat_graph.graph import ZoneSettings, build_zone_graph
from loat_graph.graph.prior import RoomPrior, build_room_priors, match_to_prior
from loat_graph.lowlevel.subgoal import ScenePlanner, SubgoalTable, edge_costs, shortest_path
from loat_graph.scenes import ObjectInstance, Pose, Scene
from loat_graph.sim.world import make_world

# Four prior zones: a chain 0 - 1 - 2 - 3 with a weak shortcut 0 - 3; 0-2 and 1-3 never touch.
PROXIMITY = np.array(
    [[1.0, 0.5, 0.0, 0.05], [0.5, 1.0, 0.25, 0.0], [0.0, 0.25, 1.0, 0.5], [0.05, 0.0, 0.5, 1.0]]
)
FEATURES = np.array(
    [
        [0.1, 0.0, 0.0],  # category 0 most frequent in zone 3, category 1 in zone 1,
        [0.2, 0.8, 0.0],  # category 2 never seen in this room type
        [0.3, 0.1, 0.0],
        [0.9, 0.2, 0.0],
    ],
    dtype=np.float32,
)


def hand_prior() -> RoomPrior:
    return RoomPrior(
        room_type="kitchen",
        vocab=("A", "B", "C"),
        features=FEATURES,
        proximity=PROXIMITY,
        path_length=np.full((4, 4), 10.0) - 10 * np.eye(4),
        share=np.full(4, 0.25),
        scenes=(),
        assignment={},
    )


def test_edge_costs():
    c = edge_costs(hand_prior())
    assert c[0, 1] == 2.0 and c[1, 2] == 4.0 and c[2, 3] == 2.0 and c[0, 3] == 20.0
    assert np.isinf(c[0, 2]) and np.isinf(c[1, 3]) and (np.diag(c) == 0).all()
    c = edge_costs(hand_prior(), "one_minus_proximity")
    assert c[0, 1] == 0.5 and c[0, 3] == 0.95 and np.isinf(c[0, 2])
    with pytest.raises(ValueError, match="kind"):
        edge_costs(hand_prior(), "euclid")


def test_dijkstra_paths_by_hand():
    c = edge_costs(hand_prior())  # 1 / proximity
    assert shortest_path(c, 0, 3) == [0, 1, 2, 3]  # 2 + 4 + 2 = 8 < 20 (the shortcut)
    assert shortest_path(c, 0, 2) == [0, 1, 2]  # 6 < 20 + 2
    assert shortest_path(c, 3, 0) == [3, 2, 1, 0]
    assert shortest_path(c, 1, 3) == [1, 2, 3]  # 6 < 2 + 20
    assert shortest_path(c, 2, 2) == [2]
    # with 1 - p the shortcut wins: 0.95 < 0.5 + 0.75 + 0.5
    assert shortest_path(edge_costs(hand_prior(), "one_minus_proximity"), 0, 3) == [0, 3]


def test_dijkstra_ties_and_unreachable():
    inf = np.inf
    c = np.array([[0, 1, 1, inf], [1, 0, inf, 1], [1, inf, 0, 1], [inf, 1, 1, 0.0]])
    assert shortest_path(c, 0, 3) == [0, 1, 3]  # 0-1-3 and 0-2-3 both cost 2: lower index
    c[3, :3] = c[:3, 3] = inf
    c[1, 3] = c[2, 3] = inf
    with pytest.raises(ValueError, match="not reachable"):
        shortest_path(c, 0, 3)


def test_subgoal_table_by_hand():
    t = SubgoalTable.build(hand_prior())
    assert t.target_zone.tolist() == [3, 1, -1]
    assert t.next_zone[0].tolist() == [1, 2, 3, 3]  # towards zone 3 along the chain
    assert t.hops[0].tolist() == [3, 2, 1, 0]
    assert t.next_zone[1].tolist() == [1, 1, 1, 2]  # towards zone 1; from 3 via 2 (6 < 20 + 2)
    assert t.hops[1].tolist() == [1, 0, 1, 2]
    assert t.next_zone[2].tolist() == [-1] * 4  # no sub-goal for a category the prior never saw


def corridor_world():
    """12 cells in a 6 x 2 corridor along +x, a Fridge beyond the left end, a Sink the right."""
    cells = np.array([(x, z) for x in range(6) for z in range(2)])
    objs = (
        ObjectInstance(
            id="Fridge|1",
            type="Fridge",
            position=(-0.6, 0.9, 0.125),
            aabb_center=(-0.6, 0.9, 0.125),
            aabb_size=(0.5, 1.8, 0.5),
        ),
        ObjectInstance(
            id="Sink|1",
            type="Sink",
            position=(1.85, 0.9, 0.125),
            aabb_center=(1.85, 0.9, 0.125),
            aabb_size=(0.5, 0.2, 0.5),
        ),
    )
    scene = Scene(
        name="Corridor", room_type="kitchen", split="train", reachable=cells, objects=objs
    )
    return make_world(scene, vocab=("Fridge", "Sink", "Toaster"), use_cache=False)


def test_scene_planner_on_a_corridor():
    world = corridor_world()
    graph = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2, map_prior="full"))
    prior = build_room_priors([graph])["kitchen"]
    planner = ScenePlanner(graph, prior, SubgoalTable.build(prior))
    assert planner.to_prior.tolist() == match_to_prior(graph, prior).tolist()
    fridge = world.vocab.index("Fridge")
    fridge_zone = int(np.argmax(prior.features[:, fridge]))
    near_fridge = int(np.argmax(graph.full_features[:, fridge]))  # the scene zone at the left end
    assert planner.to_prior[near_fridge] == fridge_zone
    p_right = world.graph.pose_id(Pose(x=1.25, z=0.0, rotation=90, horizon=0))
    assert planner.prior_zone(p_right) != fridge_zone
    assert planner.subgoal(p_right, fridge) == fridge_zone  # two zones: the target zone is next
    row, s = planner.inputs(p_right, fridge)
    assert row.sum() == pytest.approx(1.0)
    assert np.allclose(row, prior.features[fridge_zone] / prior.features[fridge_zone].sum())
    anchor = graph.cells[graph.anchor_pose[near_fridge] // 16] * graph.grid_size
    dx, dz = anchor[0] - 1.25, anchor[1] - 0.0
    rel = math.atan2(dx, dz) - math.pi / 2  # facing +x
    assert s.tolist() == pytest.approx(
        [
            1.0,
            0.0,
            0.0,
            1.0,
            prior.features[fridge_zone, fridge],
            math.sin(rel),
            math.cos(rel),
            math.hypot(dx, dz) / 5.0,
        ]
    )
    assert s[6] < -0.9  # the Fridge's zone lies behind an agent facing +x
    # in the target zone the sub-goal is that zone itself, zero hops left
    p_left = [p for p in range(graph.n_poses) if planner.prior_zone(p) == fridge_zone][0]
    _, s = planner.inputs(p_left, fridge)
    assert s[:4].tolist() == [1.0, 1.0, 1.0, 0.0]
    # a category the prior never saw: no sub-goal
    row, s = planner.inputs(p_right, world.vocab.index("Toaster"))
    assert not row.any() and not s.any()
