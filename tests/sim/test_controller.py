import numpy as np

from loat_graph.scenes import Pose
from loat_graph.sim.controller import GridController
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.world import load_world, make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]


def corridor_task(start: Pose, goal_pose: Pose) -> tuple[GridNavEnv, np.ndarray]:
    """A Mug at the far end of a corridor; the goal mask holds one pose."""
    w = make_world(make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1)]), vocab=("Mug",))
    env = GridNavEnv(w, "Mug", start)
    env.reset()
    goal = np.zeros(w.graph.n_poses, dtype=bool)
    goal[w.graph.pose_id(goal_pose)] = True
    return env, goal


def test_walks_shortest_and_stops_when_target_seen(tmp_cache):
    env, goal = corridor_task(Pose(0.0, 0.0, 0, 0), Pose(0.0, 2.5, 0, 0))
    res = GridController().go_to(env, goal)
    # 5 moves reach z = 1.25, where the Mug is seen: Done follows at once.
    assert res.done and res.success and res.steps == 6 and not res.arrived
    assert env.success and env.steps == 6


def test_arrives_and_looks_around(tmp_cache):
    env, goal = corridor_task(Pose(0.0, 1.25, 180, 0), Pose(0.0, 0.5, 180, 0))
    res = GridController(look_around=True).go_to(env, goal)
    assert res.arrived and not res.done and res.steps == 3 + 8
    assert env.pose == Pose(0.0, 0.5, 180, 0)


def test_walk_to_zone_like_goal_on_real_scene():
    w = load_world("FloorPlan1")
    env = GridNavEnv(w, "Toaster", seed=1)
    env.reset()
    cell_goal = np.zeros(w.graph.n_poses, dtype=bool)
    cell_goal[:16] = True  # every pose of cell 0
    res = GridController(stop_on_target=False).go_to(env, cell_goal)
    assert res.arrived and env.world.graph.pose_cell(env.pose_id) == 0
