import numpy as np
import pytest

from loat_graph.scenes import Pose
from loat_graph.sim.env import STEP_PENALTY, SUCCESS_REWARD, GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.world import load_world, make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]


@pytest.fixture
def world(tmp_cache):
    return make_world(
        make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1)]), vocab=("Mug",)
    )


def test_reward_done_and_success(world):
    env = GridNavEnv(world, "Mug", Pose(0.0, 0.0, 0, 0))
    obs, info = env.reset()
    assert (
        not obs["detected"][0] and info["shortest_path"] == 6
    )  # 5 moves to z=1.25 (1.45 m away), then Done
    for _ in range(5):
        obs, r, term, trunc, _ = env.step(Action.MOVE_AHEAD)
        assert r == STEP_PENALTY and not term and not trunc
    assert obs["detected"][0]
    obs, r, term, trunc, info = env.step(Action.DONE)
    assert (
        r == SUCCESS_REWARD and term and info == {"success": True, "steps": 6, "shortest_path": 6}
    )
    with pytest.raises(RuntimeError, match="finished"):
        env.step(Action.MOVE_AHEAD)


def test_strict_done_ends_a_failed_episode(world):
    env = GridNavEnv(world, "Mug", Pose(0.0, 0.0, 0, 0))
    env.reset()
    _, r, term, _, info = env.step(Action.DONE)
    assert term and r == STEP_PENALTY and info["success"] is False


def test_step_limit_truncates(world):
    env = GridNavEnv(world, "Mug", Pose(0.0, 0.0, 180, 0), max_steps=3)
    env.reset()
    for _ in range(3):
        _, _, term, trunc, _ = env.step(Action.MOVE_AHEAD)  # blocked: costs a step, no move
    assert trunc and not term and env.pose == Pose(0.0, 0.0, 180, 0)


def test_bad_tasks_are_refused(world):
    with pytest.raises(ValueError, match="unknown object category"):
        GridNavEnv(world, "Mugg")
    with pytest.raises(ValueError, match="not reachable"):
        GridNavEnv(world, "Mug", Pose(1.0, 0.0, 0, 0))
    with pytest.raises(ValueError, match="already sees"):
        GridNavEnv(world, "Mug", Pose(0.0, 1.5, 0, 0))
    real = load_world("FloorPlan1")
    with pytest.raises(ValueError, match="not visible from any pose of scene FloorPlan1"):
        GridNavEnv(real, "Egg")  # in the closed fridge


def test_random_start_never_sees_the_target():
    w = load_world("FloorPlan1")
    env = GridNavEnv(w, "Toaster", seed=3)
    for _ in range(20):
        obs, info = env.reset()
        assert not obs["detected"][env.target_idx] and info["shortest_path"] > 1


def test_noisy_detector_misses_and_false_alarms(tmp_cache):
    from loat_graph.sim.visibility import DetectorConfig

    scene = make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1), obj("Cup", 0.0, 0.0)])
    w = make_world(
        scene, DetectorConfig(miss_prob=0.5, false_positive_prob=0.5), vocab=("Cup", "Mug")
    )
    env = GridNavEnv(w, "Mug", Pose(0.0, 0.0, 0, 0), seed=0)
    env.reset()
    draws = np.array([env.detector(env.pose_id) for _ in range(400)])
    assert 0.35 < draws[:, 1].mean() < 0.65  # Mug not visible: false alarms only


def test_gymnasium_check_env_passes():
    """Gymnasium's own checker: spaces, seeding determinism, and reset()/step() observations
    that are not views of shared memory (a buffer that keeps them must not see them change)."""
    from gymnasium.utils.env_checker import check_env

    env = GridNavEnv(load_world("FloorPlan1"), "Toaster", seed=0)
    check_env(env, skip_render_check=True)
    first, _ = env.reset(seed=1)
    kept = first["detected"].copy()
    env.reset(seed=2)
    env.step(Action.MOVE_AHEAD)
    np.testing.assert_array_equal(first["detected"], kept)
    assert not np.shares_memory(first["detected"], env.world.visibility.categories)
