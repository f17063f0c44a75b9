from collections import deque

import numpy as np

from loat_graph.scenes import Pose
from loat_graph.sim.grid import Action, build_pose_graph
from loat_graph.sim.paths import UNREACHABLE, distance_to_goals
from loat_graph.sim.world import load_world
from tests.conftest import make_scene


def brute_force(next_pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Forward BFS from every pose separately (the slow, obviously right way)."""
    out = np.full(len(goal), UNREACHABLE)
    for s in range(len(goal)):
        seen, q = {s}, deque([(s, 0)])
        while q:
            p, d = q.popleft()
            if goal[p]:
                out[s] = d + 1
                break
            for a in range(Action.DONE):
                n = int(next_pose[p, a])
                if n not in seen:
                    seen.add(n)
                    q.append((n, d + 1))
    return out


def test_distances_count_done_and_match_hand_values():
    g = build_pose_graph(make_scene([(0, z) for z in range(4)], []))
    goal = np.zeros(g.n_poses, dtype=bool)
    goal[g.pose_id(Pose(0.0, 0.75, 0, 0))] = True
    d = distance_to_goals(g.next_pose, goal)
    assert d[g.pose_id(Pose(0.0, 0.75, 0, 0))] == 1  # only Done
    assert d[g.pose_id(Pose(0.0, 0.0, 0, 0))] == 4  # 3 moves + Done
    assert d[g.pose_id(Pose(0.0, 0.0, 180, 0))] == 8  # 4 rotations + 3 moves + Done
    assert d[g.pose_id(Pose(0.0, 0.0, 0, 30))] == 5  # LookUp too
    assert (
        distance_to_goals(g.next_pose, goal, count_done=False)[g.pose_id(Pose(0.0, 0.0, 0, 0))] == 3
    )
    assert (distance_to_goals(g.next_pose, np.zeros_like(goal)) == UNREACHABLE).all()


def test_multi_source_search_equals_brute_force_on_a_real_scene():
    w = load_world("FloorPlan402")
    goal = w.goal_mask("Toilet")
    fast = w.distances("Toilet")
    slow = brute_force(w.graph.next_pose, goal)
    assert (fast == slow).all()
