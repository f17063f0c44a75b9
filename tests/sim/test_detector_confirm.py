"""Re-perception: the confirmation rule, the probing controller (with one view it walks as the
grid controller), its step cost, and the online zone graph forgetting contradicted reports."""

import numpy as np
import pytest

from loat_graph.graph import OnlineZoneGraph, ZoneSettings, build_zone_graph
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.scenes import Pose
from loat_graph.sim.controller import GridController
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.detector_confirm import (
    ConfirmingController,
    ConfirmState,
    Reperception,
    probe_action,
    report_side,
)
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world, make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]


def test_confirm_state_counts_distinct_poses_in_the_last_views():
    s = ConfirmState(Reperception(confirm_views=2, probes=2))  # window of 3 views
    assert not s.observe(10, True)  # one reporting pose
    assert not s.observe(10, True)  # the same view again is not a new one
    assert not s.observe(11, False)
    assert s.observe(12, True)  # 10 and 12 reported within the last 3 views
    s.reset()
    for p, r in ((1, True), (2, False), (3, False), (4, False)):
        assert not s.observe(p, r)
    assert not s.observe(5, True)  # pose 1 left the window
    assert s.observe(6, True)
    s.reset()
    assert not s.observe(1, True) and not s.observe(2, False) and not s.observe(1, True)
    assert s.start_probe(7) and not s.start_probe(7)  # once per pose
    assert ConfirmState(Reperception()).observe(3, True)  # one view: the first report
    assert not ConfirmState(Reperception(probes=0)).start_probe(3)


def test_probe_actions_turn_towards_the_report():
    # Heading 0 faces +z: a report at +x is to the right.
    assert report_side(0.0, 0.0, 0.0, 1.0, 1.0) == 1 and report_side(0.0, 0.0, 0.0, -1.0, 1.0) == -1
    assert report_side(0.0, 0.0, 90.0, 1.0, -1.0) == 1 and report_side(0, 0, 0, np.nan, 1) == 1
    pose_h0, pose_h30 = 32, 33  # horizon index = pose id % 2
    assert [probe_action(pose_h0, k, 1) for k in range(3)] == [
        Action.ROTATE_RIGHT,
        Action.LOOK_DOWN,
        Action.ROTATE_LEFT,
    ]
    assert [probe_action(pose_h30, k, -1) for k in range(3)] == [
        Action.ROTATE_LEFT,
        Action.LOOK_UP,
        Action.ROTATE_RIGHT,
    ]


def test_settings_are_checked():
    with pytest.raises(ValueError, match="confirm_views=0"):
        Reperception(confirm_views=0)
    with pytest.raises(ValueError, match="probes=4"):
        Reperception(probes=4)
    with pytest.raises(ValueError, match="forget_after=-1"):
        Reperception(forget_after=-1)


def _noisy(seed: int, world) -> GridNavEnv:
    env = GridNavEnv(world, "Mug", Pose(0.0, 0.0, 0, 0), seed=seed)
    env.reset()
    return env


def test_one_view_walks_as_the_grid_controller():
    world = load_world("FloorPlan1", DetectorConfig(noise=NoiseModel(clutter_rate=0.01)))
    rng = np.random.default_rng(0)
    for seed in range(30):
        goal = np.zeros(world.graph.n_poses, dtype=bool)
        goal[rng.choice(world.graph.n_poses, 3)] = True
        turn = seed % 2 == 0
        runs = []
        for ctl in (
            GridController(look_around=turn),
            ConfirmingController(ConfirmState(Reperception()), look_around=turn),
        ):
            env = GridNavEnv(world, "Toaster", seed=seed)
            env.reset()
            seen: list = []
            res = ctl.go_to(env, goal, on_pose=lambda p, d, seen=seen: seen.append((p, d.copy())))
            runs.append(
                (
                    res.steps,
                    res.reward,
                    res.done,
                    res.success,
                    res.arrived,
                    res.seen.tolist(),
                    env.pose_id,
                    [(p, d.tolist()) for p, d in seen],
                )
            )
        assert runs[0] == runs[1]


def test_a_false_report_needs_confirming_and_looks_cost_steps(tmp_cache):
    # No Mug in view anywhere near the start; clutter invents one now and then.
    scene = make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1)])
    world = make_world(scene, DetectorConfig(noise=NoiseModel(clutter_rate=0.05)), vocab=("Mug",))
    far = np.zeros(world.graph.n_poses, dtype=bool)
    far[world.graph.pose_id(Pose(0.0, 2.5, 0, 0))] = True
    false_done = {1: 0, 2: 0}
    extra = []
    for seed in range(300):
        steps = {}
        for views in (1, 2):
            env = _noisy(seed, world)
            ctl = (
                GridController()
                if views == 1
                else ConfirmingController(ConfirmState(Reperception(confirm_views=2)))
            )
            ctl.go_to(env, far)
            false_done[views] += env.called_done and not env.success
            steps[views] = env.steps
        if env.success:
            extra.append(steps[2] - steps[1])
    assert false_done[1] > 30 and false_done[2] < false_done[1] / 3
    assert extra and min(extra) >= 0 and np.mean(extra) > 0  # confirming costs steps


def test_zone_env_with_reperception_lowers_false_done_on_real_scenes():
    graphs = SceneGraphs()
    world = load_world(
        "FloorPlan1", DetectorConfig(noise=NoiseModel(look_alike_rate=0.5, clutter_rate=0.02))
    )
    graph, prior = graphs.get("FloorPlan1")
    counts = {}
    for rp in (Reperception(), Reperception(confirm_views=2, forget_after=2)):
        fd = 0
        for seed in range(30):
            env = GridNavEnv(world, "Mug", seed=seed)
            env.reset()
            zenv = ZoneNavEnv(graph, prior, reperception=rp)
            obs, rng = zenv.reset(env), np.random.default_rng(seed)
            while obs is not None:
                obs, _ = zenv.step(int(rng.choice(np.flatnonzero(obs.valid))))
            fd += env.called_done and not env.success
        counts[rp.confirm_views] = fd
    assert counts[1] >= 5 and counts[2] < counts[1] / 2


@pytest.fixture
def corridor_graph(tmp_cache):
    cells = [(x, z) for x in range(6) for z in range(2)]
    scene = make_scene(cells, [obj("Fridge", -0.6, 0.125, size=0.5)])
    world = make_world(scene, vocab=("Apple", "Fridge"), use_cache=False)
    return world, build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))


def test_online_graph_forgets_a_report_its_place_contradicts(corridor_graph):
    world, g = corridor_graph
    online = OnlineZoneGraph(g, forget_after=2)
    apple = np.array([True, False])
    nothing = np.zeros(2, dtype=bool)
    at = lambda x, z, rot: world.graph.pose_id(Pose(x, z, rot, 0))  # noqa: E731
    pos = np.array([[0.75, 0.6], [np.nan, np.nan]])  # an Apple reported 0.6 m ahead
    zone = online.update(at(0.75, 0.0, 0), apple, pos)
    assert online.seen[0] and online.features[zone, 0] > 0
    online.update(at(0.75, 0.0, 180), nothing, pos)  # facing away: not a view of the place
    online.update(at(0.75, 0.25, 0), nothing, pos)  # a miss
    assert online.seen[0] and not online.forgotten
    online.update(at(1.0, 0.25, 0), apple, pos)  # seen again: misses start over
    online.update(at(0.75, 0.25, 0), nothing, pos)
    assert online.seen[0]
    online.update(at(0.5, 0.25, 0), nothing, pos)  # the second miss in a row
    assert not online.seen[0] and online.forgotten == ["Apple"]
    np.testing.assert_array_equal(online.features[:, 0], g.features[:, 0])
    assert "Apple" not in online.attached
    with pytest.raises(ValueError, match="needs the reports' positions"):
        online.update(at(0.75, 0.0, 0), apple)
    plain = OnlineZoneGraph(g)  # default: never forgets, positions unused
    plain.update(at(0.75, 0.0, 0), apple)
    for x in (0.5, 0.75, 1.0):
        plain.update(at(x, 0.25, 0), nothing, pos)
    assert plain.seen[0]
