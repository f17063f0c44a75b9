"""The walks to zones (``loat_graph.policy.walks``): tie-broken shortest paths and the ``near``
end pose, on real scenes and the shipped pose model."""

from __future__ import annotations

import numpy as np
import pytest

from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables
from loat_graph.policy.walks import NEAR_COST, SceneWalks, belief_walks, candidate_poses
from loat_graph.sim.controller import MOVES, tie_broken_moves
from loat_graph.sim.paths import distances_to_poses
from loat_graph.sim.world import load_world

SCENE = "FloorPlan1"


@pytest.fixture(scope="module")
def scene():
    graphs = SceneGraphs()
    world = load_world(SCENE)
    graph = graphs.graph(SCENE)
    target = world.vocab.index("Mug")  # one the scene shows
    return graphs, world, graph, target


def _walk(table, zone, pose, next_pose):
    """The poses a walk with ``table``'s moves passes from ``pose`` (its end last)."""
    out = [pose]
    while table.dist[zone, out[-1]] > 0:
        out.append(int(next_pose[out[-1], table.moves[zone, out[-1]]]))
        assert len(out) < 500
    return out


def test_tie_broken_moves_take_the_shortest_path_of_largest_value(scene):
    """Against every shortest path enumerated by brute force: the moves lower the distance by
    one at each step, and the path they take has the largest summed value (the goal's
    included); with a constant value they are the greedy walk's."""
    _, world, _, _ = scene
    nxt = world.graph.next_pose
    rng = np.random.default_rng(0)
    goal = int(rng.integers(world.graph.n_poses))
    d = distances_to_poses(nxt, [goal], world.reverse)  # (1, P)
    value = rng.random(world.graph.n_poses)
    moves = tie_broken_moves(nxt, d, value)[0]
    moves_ids = [int(a) for a in MOVES]

    def best(p):  # the largest value sum over the shortest paths from p
        if d[0, p] == 0:
            return value[p]
        return value[p] + max(best(nxt[p, a]) for a in moves_ids if d[0, nxt[p, a]] == d[0, p] - 1)

    starts = np.flatnonzero((d[0] >= 1) & (d[0] <= 6))
    assert len(starts) > 20
    for p in rng.choice(starts, 20, replace=False):
        q, total = int(p), 0.0
        while d[0, q] > 0:
            total += value[q]
            step = int(nxt[q, moves[q]])
            assert d[0, step] == d[0, q] - 1
            q = step
        assert q == goal
        assert total + value[goal] == pytest.approx(best(int(p)))
    greedy = tie_broken_moves(nxt, d, np.zeros(world.graph.n_poses))[0]
    p = int(starts[0])
    a = next(a for a in moves_ids if d[0, nxt[p, a]] == d[0, p] - 1)  # SAVN's order
    assert greedy[p] == a


def test_tie_broken_moves_avoid_worthless_poses(scene):
    """With a value on the poses of one shortest path only, every walk still takes the shortest
    path's number of actions, and a walk that can avoid those poses does."""
    _, world, _, _ = scene
    nxt = world.graph.next_pose
    d = distances_to_poses(nxt, [len(nxt) // 2], world.reverse)  # (1, P)

    def walk(start: int, table: np.ndarray) -> list[int]:
        path = [start]
        while d[0, path[-1]] > 0:
            path.append(int(nxt[path[-1], table[path[-1]]]))
        return path

    far = int(np.flatnonzero(d[0] == d.max())[0])
    greedy = walk(far, tie_broken_moves(nxt, d, np.ones(len(nxt)))[0])
    value = np.ones(len(nxt))
    value[greedy[1:-1]] = 0.0  # the greedy walk's poses are worth nothing
    other = walk(far, tie_broken_moves(nxt, d, value)[0])
    assert len(other) == len(greedy) == d[0, far] + 1
    assert value[other].sum() > value[greedy].sum()
    unreachable = tie_broken_moves(nxt, np.where(d < 0, -1, d), value)[0][d[0] <= 0]
    assert (unreachable == 0).all()  # no move at the goal or where it cannot be reached


@pytest.mark.parametrize("walk_goal", ["pose_model_ties", "near"])
def test_belief_walks_take_exactly_their_distance(scene, walk_goal):
    """From every pose, the walk to each zone takes exactly ``dist`` actions and ends at a pose
    of the zone; ``pose_model_ties`` ends at ``pose_model``'s goals with the same distances;
    ``near`` ends, from each pose, at the candidate of best p - cost * d."""
    graphs, world, graph, t = scene
    walks = graphs.walks_of(graph, graphs.room_prior(SCENE), world, walk_goal, cache=False)
    table = walks.table(t)
    nxt = world.graph.next_pose
    goals = graphs.walk_goals(SCENE, "pose_model")[:, t]
    fixed = graphs.scene_walks(SCENE, "pose_model").table(t)
    belief = walks.belief(t)
    cands = candidate_poses(graph, belief, 16)
    d_cands = [distances_to_poses(nxt, c, world.reverse) for c in cands]
    ends_seen = set()
    for z in range(graph.n_zones):
        for p in range(0, graph.n_poses, 11):
            if table.dist[z, p] < 0:
                continue
            path = _walk(table, z, p, nxt)
            assert len(path) - 1 == table.dist[z, p]
            end = path[-1]
            assert graph.pose_zone[end] == z
            ends_seen.add((z, end))
            if walk_goal == "pose_model_ties":
                assert end == goals[z] and table.dist[z, p] == fixed.dist[z, p]
            else:
                score = belief[cands[z]] - NEAR_COST * d_cands[z][:, p]
                k = list(cands[z]).index(end)
                assert score[k] >= score.max() - 1e-5
                assert (
                    table.dist[z, p] <= fixed.dist[z, p] or belief[end] >= belief[goals[z]] - 1e-5
                )
    n_ends = len(ends_seen)
    assert (n_ends > graph.n_zones) == (walk_goal == "near"), n_ends


def test_near_best_walks_near_then_on_to_the_pose_model_goal(scene):
    """``near_best``: from every pose, the first leg is ``near``'s walk and the second
    ``pose_model_ties``'s from where it ended, so every walk ends at ``pose_model``'s goal, takes
    exactly ``dist`` actions (the legs' sum) and is 0 only there; ``ends`` agrees with walking."""
    graphs, world, graph, t = scene
    room = graphs.room_prior(SCENE)
    table = graphs.walks_of(graph, room, world, "near_best", cache=False).table(t)
    near = graphs.walks_of(graph, room, world, "near", cache=False).table(t)
    ties = graphs.walks_of(graph, room, world, "pose_model_ties", cache=False).table(t)
    assert table.legs is not None
    assert np.array_equal(table.legs[0].moves, near.moves)
    assert np.array_equal(table.legs[1].moves, ties.moves)
    nxt = world.graph.next_pose
    goals = graphs.walk_goals(SCENE, "near_best")[:, t]
    assert np.array_equal(goals, graphs.walk_goals(SCENE, "pose_model")[:, t])
    ends = near.ends(nxt)
    longer = 0
    for z in range(graph.n_zones):
        assert np.flatnonzero(table.dist[z] == 0).tolist() == [goals[z]]
        for p in range(0, graph.n_poses, 13):
            if table.dist[z, p] < 0:
                continue
            first = _walk(near, z, p, nxt)
            assert ends[z, p] == first[-1]
            second = _walk(ties, z, first[-1], nxt)
            legs = table.walk(z, p, nxt)
            assert [e for _, _, e in legs] == [first[-1], goals[z]]
            assert table.dist[z, p] == len(first) + len(second) - 2
            assert table.dist[z, p] >= ties.dist[z, p]
            longer += table.dist[z, p] > ties.dist[z, p]
    assert longer > 0  # some walks pass a nearer candidate first


def test_one_candidate_is_the_pose_model_goal(scene):
    graphs, world, graph, t = scene
    belief = graphs.walks_of(graph, graphs.room_prior(SCENE), world, "near", cache=False).belief
    one = belief_walks(graph, world, belief(t), 1)
    ties = graphs.walks_of(graph, graphs.room_prior(SCENE), world, "pose_model_ties", cache=False)
    assert np.array_equal(one.dist, ties.table(t).dist)
    assert np.array_equal(one.moves, ties.table(t).moves)


def test_the_walk_table_cache_is_checked_and_rebuilt(scene, tmp_path, monkeypatch, caplog):
    graphs, world, graph, t = scene
    monkeypatch.setenv("LOAT_GRAPH_CACHE", str(tmp_path))
    room = graphs.room_prior(SCENE)
    good = graphs.walks_of(graph, room, world, "near").table(t)
    files = sorted((tmp_path / "walk_tables").glob("*.npz"))
    assert len(files) == 2
    again = graphs.walks_of(graph, room, world, "near").table(t)  # read back
    assert np.array_equal(again.moves, good.moves) and np.array_equal(again.dist, good.dist)
    for f in files:
        f.write_bytes(b"garbage")
    with caplog.at_level("WARNING"):
        rebuilt = graphs.walks_of(graph, room, world, "near").table(t)
    assert "rebuilding" in caplog.text
    assert np.array_equal(rebuilt.moves, good.moves) and np.array_equal(rebuilt.dist, good.dist)


def test_bad_walk_settings_are_refused(scene):
    graphs, world, graph, _ = scene
    with pytest.raises(ValueError, match="walk_goal='middle'"):
        SceneWalks(graph, world, "middle")
    with pytest.raises(ValueError, match="pose model's probabilities"):
        SceneWalks(graph, world, "near")
    goals = graphs.walk_goals(SCENE, "pose_model").copy()
    goals[0, 0] = goals[1, 0]  # zone 0's goal a pose of zone 1
    with pytest.raises(ValueError, match="a goal is not a pose of its zone"):
        SceneWalks(graph, world, "pose_model", goals=goals)
    with pytest.raises(ValueError, match="depends on where the agent stands"):
        graphs.walk_goals(SCENE, "near")
    with pytest.raises(ValueError, match="not in the vocabulary"):
        ZoneTables([world], graphs, walk_goal="near", targets=["Mugg"])
    tables = ZoneTables([world], graphs, walk_goal="near", targets=["Mug"])
    env = VecZoneEnv(tables, 1)
    env.reset_one(0, SCENE, "Mug", 0, 10)
    with pytest.raises(ValueError, match="no walk_goal=near tables for Apple in FloorPlan1"):
        env.reset_one(0, SCENE, "Apple", 0, 10)
