import numpy as np
import pytest

from loat_graph.scenes import Pose
from loat_graph.sim.grid import Action, build_pose_graph, largest_component
from tests.conftest import make_scene

# A 3 x 3 block of cells with (1, 1) missing is a ring; (5, 5) is an island.
RING = [(x, z) for x in range(3) for z in range(3) if (x, z) != (1, 1)] + [(5, 5)]


def test_largest_component_drops_islands():
    cells = largest_component(np.array(RING))
    assert len(cells) == 8 and (5, 5) not in map(tuple, cells.tolist())


def test_actions_follow_the_protocol():
    g = build_pose_graph(make_scene(RING, []))
    assert g.n_cells == 8 and g.n_poses == 8 * 16 and g.n_cells_total == 9
    p = g.pose_id(Pose(0.0, 0.0, 0, 0))
    nxt = g.next_pose
    assert g.pose(nxt[p, Action.MOVE_AHEAD]) == Pose(0.0, 0.25, 0, 0)  # heading 0 faces +z
    assert g.pose(nxt[p, Action.ROTATE_RIGHT]) == Pose(0.0, 0.0, 45, 0)
    assert g.pose(nxt[p, Action.ROTATE_LEFT]) == Pose(0.0, 0.0, 315, 0)
    assert g.pose(nxt[p, Action.LOOK_DOWN]) == Pose(0.0, 0.0, 0, 30)
    assert nxt[p, Action.LOOK_UP] == p  # already level
    assert nxt[p, Action.DONE] == p
    east = g.pose_id(Pose(0.0, 0.0, 90, 30))
    assert g.pose(nxt[east, Action.MOVE_AHEAD]) == Pose(0.25, 0.0, 90, 30)
    # Diagonal from (0,0) to (1,1): the target cell is missing -> blocked, pose unchanged.
    ne = g.pose_id(Pose(0.0, 0.0, 45, 0))
    assert nxt[ne, Action.MOVE_AHEAD] == ne
    # West from (0,0): off the grid -> blocked.
    west = g.pose_id(Pose(0.0, 0.0, 270, 0))
    assert nxt[west, Action.MOVE_AHEAD] == west


def test_diagonal_needs_both_orthogonal_neighbours():
    full = [(x, z) for x in range(2) for z in range(2)]
    g = build_pose_graph(make_scene(full, []))
    ne = g.pose_id(Pose(0.0, 0.0, 45, 0))
    assert g.pose(g.next_pose[ne, Action.MOVE_AHEAD]) == Pose(0.25, 0.25, 45, 0)
    g2 = build_pose_graph(make_scene([(0, 0), (1, 0), (1, 1)], []))
    ne2 = g2.pose_id(Pose(0.0, 0.0, 45, 0))
    assert g2.next_pose[ne2, Action.MOVE_AHEAD] == ne2  # (0, 1) missing


def test_pose_ids_round_trip_and_bad_poses_are_refused():
    g = build_pose_graph(make_scene(RING, []))
    for pid in range(g.n_poses):
        assert g.pose_id(g.pose(pid)) == pid
    with pytest.raises(ValueError, match="not reachable"):
        g.pose_id(Pose(0.25, 0.25, 0, 0))
    with pytest.raises(ValueError, match="horizon"):
        g.pose_id(Pose(0.0, 0.0, 0, 60))
    with pytest.raises(ValueError, match="grid"):
        g.pose_id(Pose(0.1, 0.0, 0, 0))


def _dict_move_table(cells: np.ndarray) -> np.ndarray:
    """MoveAhead targets by per-cell dict lookups: the reference for the dense index."""
    from loat_graph.sim.grid import HEADING_STEPS

    index = {tuple(c): i for i, c in enumerate(cells.tolist())}
    out = np.empty((len(cells), 8), dtype=np.int64)
    for i, (x, z) in enumerate(cells.tolist()):
        for h, (dx, dz) in enumerate(HEADING_STEPS.tolist()):
            j = index.get((x + dx, z + dz))
            if dx and dz and ((x + dx, z) not in index or (x, z + dz) not in index):
                j = None
            out[i, h] = i if j is None else j
    return out


def test_dense_index_agrees_with_dict_lookups_on_random_grids():
    from loat_graph.sim.grid import N_HEADINGS, unique_cells

    rng = np.random.default_rng(0)
    for trial in range(20):
        offset = rng.integers(-30, 30, size=2)
        cells = np.argwhere(rng.random((9, 7)) < 0.7) + offset  # negative coordinates too
        assert (unique_cells(np.vstack([cells, cells[:5]])) == np.unique(cells, axis=0)).all()
        g = build_pose_graph(make_scene(cells.tolist(), []))
        # Horizon-0 poses in (cell, heading) order; a pose id // 16 is its cell.
        move = g.next_pose[0::2, Action.MOVE_AHEAD].reshape(g.n_cells, N_HEADINGS) // 16
        assert (move == _dict_move_table(g.cells)).all(), trial
        # Cells outside the bounding box (past its padding too) are refused, never wrapped.
        lo = g.cells.min(0)
        for cx, cz in ((lo[0] - 1, lo[1]), (lo[0] - 2, lo[1]), (lo[0] - 40, lo[1] + 100)):
            with pytest.raises(ValueError, match="not reachable"):
                g.pose_id(Pose(float(cx) * 0.25, float(cz) * 0.25, 0, 0))


def test_cells_spanning_a_huge_box_are_refused_with_the_scene_named():
    # Reachable positions written in millimetres instead of cell indices.
    scene = make_scene([(0, 0), (0, 1), (250_000, 250_000)], [], name="Mine1")
    with pytest.raises(
        ValueError, match=r"scene Mine1: reachable cells span a box .* cell indices"
    ):
        build_pose_graph(scene)
