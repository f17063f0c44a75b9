"""ZoneNavEnv against hand-worked cases on a corridor built in the test: anchor walks, first
sight, local searches, the exhausted-zone mask, the "nothing left" turn, rewards and the step
limit; and the lookahead's prediction of the same decisions.

The corridor is one cell wide, cells (0, 0) .. (0, 11), 0.25 m apart, so cell c is at
z = 0.25 c and pose ids are ``(c * 8 + heading) * 2 + horizon`` (heading 0 faces +z). A Mug at
the far end (z = 2.75) is seen from cells 5-10 facing it (headings 0, 45, 315), nowhere from
cells 0-4. Zones: 0 = cells 0-1 (anchor cell 0 facing +z, pose 0), 1 = cells 2-4 (anchor cell 2
facing +z, pose 32), 2 = cells 5-11 (anchor cell 8 facing +z, pose 128).
"""

from __future__ import annotations

import numpy as np
import pytest

from loat_graph.baselines.lookahead import ZoneState, simulate_decision, valid_zones
from loat_graph.graph import ZoneGraph
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneRules, anchor_distances
from loat_graph.scenes import Pose
from loat_graph.sim.env import STEP_PENALTY, SUCCESS_REWARD, GridNavEnv
from loat_graph.sim.grid import POSES_PER_CELL, Action
from loat_graph.sim.world import make_world
from tests.conftest import make_scene, obj

CORRIDOR = [(0, z) for z in range(12)]
CELL_ZONE = np.array([0, 0, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2])
ANCHORS = np.array([0, 32, 128])


def pose_id(cell: int, heading: int = 0, horizon: int = 0) -> int:
    return (cell * 8 + heading) * 2 + horizon


class RecordingEnv(GridNavEnv):
    """A GridNavEnv that keeps every low-level action and its reward."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.log: list[tuple[int, float]] = []

    def step_raw(self, action: int):  # noqa: ANN201 - StepResult
        res = super().step_raw(action)
        self.log.append((int(action), res.reward))
        return res


def zone_graph(scene, cells, cell_zone, anchors, vocab=("Mug",)) -> ZoneGraph:
    """A zone graph made by hand: zone ``cell_zone[c]`` for cell c, anchors given, no map prior."""
    k, v = len(anchors), len(vocab)
    return ZoneGraph(
        scene=scene.name,
        room_type=scene.room_type,
        split=scene.split,
        n_zones=k,
        vocab=tuple(vocab),
        cells=np.asarray(cells),
        grid_size=0.25,
        pose_zone=np.repeat(cell_zone, POSES_PER_CELL),
        recorded=np.zeros(v, bool),
        features=np.zeros((k, v), np.float32),
        full_features=np.zeros((k, v), np.float32),
        centroid=np.zeros((k, 2)),
        anchor_pose=np.asarray(anchors),
        proximity=np.eye(k),
        path_length=np.zeros((k, k), np.int64),
        object_zone={},
    )


@pytest.fixture
def corridor(tmp_cache):
    world = make_world(
        make_scene(CORRIDOR, [obj("Mug", 0.0, 2.75, y=1.2, size=0.1)]), vocab=("Mug",)
    )
    return world, zone_graph(world.scene, world.graph.cells, CELL_ZONE, ANCHORS, world.vocab)


def start(world, graph, max_steps: int | None = None, look_around: bool = False):
    env = RecordingEnv(world, "Mug", Pose(0.0, 0.0, 0, 0), max_steps=max_steps)
    env.reset()
    zenv = ZoneNavEnv(graph, look_around=look_around)
    return env, zenv, zenv.reset(env)


def test_the_corridor_is_as_the_module_says(corridor):
    world, graph = corridor
    seeing = np.flatnonzero(world.goal_mask("Mug")) // POSES_PER_CELL
    assert seeing.min() == 5 and world.goal_mask("Mug")[pose_id(5, 0)]
    assert not world.goal_mask("Mug")[pose_id(5, 2)]  # facing +x at cell 5: not in view
    np.testing.assert_array_equal(anchor_distances(graph, world)[:, 0], [0, 2, 8])


def test_a_sequence_of_decisions_by_hand(corridor):
    world, graph = corridor
    env, zenv, obs = start(world, graph)
    assert obs.agent_zone == 0 and obs.valid.all() and not obs.visited.any()
    np.testing.assert_allclose(obs.anchor_dist, [0.0, 0.02, 0.08])
    assert zenv.visited_cells.tolist() == [True] + [False] * 11

    def decide(zone: int, steps: int, pose: int, cells: int) -> None:
        nonlocal obs
        n0 = len(env.log)
        obs, res = zenv.step(zone)
        assert res.steps == steps == len(env.log) - n0
        assert res.reward == pytest.approx(STEP_PENALTY * steps)
        assert not res.done and obs is not None and env.pose_id == pose
        assert zenv.visited_cells.tolist() == [True] * cells + [False] * (12 - cells)
        assert zenv.visited[zone]

    # Zone 1 from the start: an anchor walk of two MoveAheads (cells 1 and 2 reached). Zone 0
    # (cells 0, 1) is now exhausted, but the agent is not at its anchor, so it stays valid.
    decide(1, steps=2, pose=pose_id(2), cells=3)
    assert [a for a, _ in env.log] == [Action.MOVE_AHEAD] * 2
    assert obs.agent_zone == 1 and obs.valid.all()
    # Zone 1 again, at its anchor: a local search, to the nearest unreached cell of the zone
    # (cell 3: one MoveAhead) and a full circle there (8 RotateRight).
    decide(1, steps=1 + 8, pose=pose_id(3), cells=4)
    assert [a for a, _ in env.log[-9:]] == [Action.MOVE_AHEAD] + [Action.ROTATE_RIGHT] * 8
    # Zone 1 again, inside it after choosing it before but off its anchor: searched again (to
    # cell 4), not walked back to the anchor.
    decide(1, steps=1 + 8, pose=pose_id(4), cells=5)
    # Zone 1 again: no cell left to reach, so one RotateRight (heading 45), still a step.
    assert obs.valid[1]  # exhausted, but the agent is not at its anchor
    decide(1, steps=1, pose=pose_id(4, heading=1), cells=5)
    assert env.log[-1][0] == Action.ROTATE_RIGHT
    # Back to zone 0's anchor (cell 0 facing +z) from cell 4 facing 45: three turns to face -z,
    # four moves, four turns back. Zone 0 is exhausted and the agent stands at its anchor: the
    # only zone it may not choose.
    decide(0, steps=3 + 4 + 4, pose=pose_id(0), cells=5)
    assert obs.valid.tolist() == [False, True, True]
    # Zone 2 (anchor cell 8): the walk sees the Mug at cell 5 and Done follows at once.
    n0 = len(env.log)
    obs, res = zenv.step(2)
    assert obs is None and res.done and res.success and env.success
    assert res.steps == 5 + 1 and [a for a, _ in env.log[n0:]][-1] == Action.DONE
    assert res.reward == pytest.approx(5 * STEP_PENALTY + SUCCESS_REWARD)
    assert env.pose_id == pose_id(5) and env.steps == 2 + 9 + 9 + 1 + 11 + 6


def test_decision_reward_is_the_sum_of_its_steps(corridor):
    world, graph = corridor
    rng = np.random.default_rng(0)
    decisions = 0
    for episode in range(30):
        env, zenv, obs = start(world, graph, look_around=bool(episode % 2))
        while obs is not None:
            # Half the time the agent's own zone: local searches and turns get exercised.
            zone = obs.agent_zone if rng.random() < 0.5 else rng.choice(np.flatnonzero(obs.valid))
            if not obs.valid[zone]:
                zone = int(np.flatnonzero(obs.valid)[0])
            n0, steps0 = len(env.log), env.steps
            obs, res = zenv.step(int(zone))
            rewards = [r for _, r in env.log[n0:]]
            assert res.steps == len(rewards) == env.steps - steps0 >= 1
            assert res.reward == sum(rewards)  # summed in order: equal to the bit
            assert res.done == env.done and res.success == env.success
            decisions += 1
        assert env.steps <= env.max_steps
    assert decisions > 60


def test_step_limit_cuts_a_decision(corridor):
    world, graph = corridor
    env, zenv, obs = start(world, graph, max_steps=10)
    obs, res = zenv.step(1)  # 2 steps
    assert res.steps == 2 and obs is not None
    assert obs.step_fraction == pytest.approx(0.2)
    obs, res = zenv.step(1)  # the search would take 9: cut after 8, in the full circle
    assert obs is None and res.done and not res.success and not env.called_done
    assert res.steps == 8 and env.steps == 10
    assert res.reward == pytest.approx(8 * STEP_PENALTY)
    # The limit also cuts a walk that would see the target on the limit's own step.
    env, zenv, obs = start(world, graph, max_steps=5)
    obs, res = zenv.step(2)  # the 5th MoveAhead reaches cell 5, which sees the Mug
    assert obs is None and res.done and not res.success and res.steps == 5
    assert env.pose_id == pose_id(5)


def test_look_around_on_arrival(corridor):
    world, graph = corridor
    env, zenv, obs = start(world, graph, look_around=True)
    obs, res = zenv.step(1)  # two moves, then a full circle at the anchor
    assert res.steps == 2 + 8 and env.pose_id == pose_id(2)


def test_valid_rule():
    """Two zones of two cells; ZoneRules on its own, with a made-up anchor distance table."""
    anchors = [pose_id(0), pose_id(2)]
    scene = make_scene([(0, z) for z in range(4)], [])
    graph = zone_graph(scene, [(0, z) for z in range(4)], [0, 0, 1, 1], anchors)
    dist = np.ones((2, graph.n_poses), np.int32)
    dist[0, anchors[0]] = dist[1, anchors[1]] = 0
    rules = ZoneRules(graph, dist, (np.array([0, 1]), np.array([2, 3])))
    cells = np.array([True, True, False, False])
    assert rules.exhausted(cells).tolist() == [True, False]
    assert rules.valid(anchors[0], cells).tolist() == [False, True]  # at an exhausted anchor
    assert rules.valid(anchors[1], cells).tolist() == [True, True]  # anchor of a fresh zone
    assert rules.valid(pose_id(1), cells).tolist() == [True, True]  # inside, off the anchor
    # A single zone, exhausted, its anchor underfoot: nothing would be valid, so all are.
    one = ZoneRules(graph, dist[:1], (np.array([0, 1]),))
    assert one.valid(anchors[0], cells).tolist() == [True]


def test_out_of_range_zone_is_refused(corridor):
    world, graph = corridor
    env, zenv, _ = start(world, graph)
    with pytest.raises(ValueError, match="out of range"):
        zenv.step(3)
    assert env.steps == 0


def test_the_lookahead_predicts_the_hand_worked_decisions(corridor):
    world, graph = corridor
    env, zenv, obs = start(world, graph)
    for zone, sees in ((1, None), (1, None), (1, None), (1, None), (0, None), (2, 5)):
        state = ZoneState.of(zenv)
        assert np.array_equal(valid_zones(zenv, state), obs.valid)
        pred = simulate_decision(zenv, state, zone, env.goal)
        assert env.steps == state.steps and env.pose_id == state.pose  # nothing stepped
        obs, res = zenv.step(zone)
        assert pred.sees == sees and pred.state.pose == env.pose_id
        assert len(pred.poses) == res.steps - (sees is not None)
        # The state after: at the pose that sees, before the Done, when the target is seen.
        assert pred.state.steps == env.steps - (sees is not None)
        if obs is not None:
            assert np.array_equal(pred.state.visited_cells, zenv.visited_cells)
            assert np.array_equal(pred.state.visited, zenv.visited)
