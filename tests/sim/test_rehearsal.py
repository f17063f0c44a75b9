"""A Rehearsal walks as the episode would, without touching it."""

import numpy as np

from loat_graph.scenes import Pose
from loat_graph.sim.controller import GridController, Rehearsal
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.world import make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]


def corridor_env(max_steps=None) -> GridNavEnv:
    w = make_world(make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1)]), vocab=("Mug",))
    env = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 0, 0), max_steps=max_steps)
    env.reset()
    return env


def test_rehearsal_matches_the_real_walk_and_leaves_it_alone(tmp_cache):
    env = corridor_env()
    far = np.zeros(env.world.graph.n_poses, dtype=bool)
    far[env.world.graph.pose_id(Pose(0.0, 2.75, 0, 0))] = True
    sim = Rehearsal.of(env, env.goal, env.pose_id, env.steps)
    rehearsed = GridController().go_to(sim, far)
    assert (env.pose_id, env.steps, env.done) == (0, 0, False)  # untouched
    real = GridController().go_to(env, far)
    # 5 MoveAhead reach z = 1.25, which sees the Mug: Done (not among the recorded poses).
    assert rehearsed.steps == real.steps == 6 and rehearsed.success and real.success
    assert sim.pose_id == env.pose_id and sim.steps == env.steps == 6
    assert sim.poses == [env.world.graph.pose_id(Pose(0.0, 0.25 * k, 0, 0)) for k in range(1, 6)]
    assert rehearsed.reward == real.reward


def test_rehearsal_step_limit_and_none(tmp_cache):
    env = corridor_env(max_steps=20)
    nothing = np.zeros(env.world.graph.n_poses, dtype=bool)
    far = nothing.copy()
    far[env.world.graph.pose_id(Pose(0.0, 2.75, 0, 0))] = True
    sim = Rehearsal.of(env, nothing, env.pose_id, steps=17)  # 3 actions left
    res = GridController().go_to(sim, far)
    assert res.done and not res.success and sim.steps == 20 and len(sim.poses) == 3
    sim = Rehearsal(env.world, nothing, env.pose_id, steps=95)  # no step limit (the room: 100)
    res = GridController(look_around=True).go_to(sim, far)
    assert res.arrived and not res.done and res.steps == 11 + 8
    assert sim.poses[-1] == sim.pose_id == env.world.graph.pose_id(Pose(0.0, 2.75, 0, 0))
    # The turn: one RotateRight, checked where it ends.
    seen_right = nothing.copy()
    seen_right[env.world.graph.next_pose[sim.pose_id, Action.ROTATE_RIGHT]] = True
    sim = Rehearsal(env.world, seen_right, sim.pose_id)
    res = GridController().turn(sim)
    assert res.steps == 2 and res.success  # RotateRight, then Done
