"""Replay check: fed the poses and detections of simulated episodes, the Navigator takes the
in-simulator agent's decisions and stops where it issued Done, for every checkpoint that loads
(fresh untrained policies when no released one does), with the exact and the realistic detector."""

from __future__ import annotations

import pytest

from loat_graph.a3c.method import load_agent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import episode_seed
from loat_graph.runtime.trajectory import (
    navigator_for,
    read_trajectory,
    record_episode,
    replay,
    write_trajectory,
)
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.detector_confirm import Reperception
from loat_graph.sim.env import Detector
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world
from tests.runtime.conftest import checkpoint_params

DETECTORS = {"exact": DetectorConfig(), "realistic": DetectorConfig(noise=NoiseModel())}
#: Clutter reports the target now and then, at the start pose too: every path of the rules.
CLUTTERED = DetectorConfig(noise=NoiseModel(clutter_rate=0.05))


def _episodes(n: int = 3) -> list:
    eps = load_episodes(suite_episode_file("small", "test"))
    return [eps[int(i * len(eps) / n) + 7] for i in range(n)]  # one per room type or so


def _check(traj, nav) -> None:
    res = replay(traj, nav)
    sim = traj.header
    assert list(res.decisions) == sim["decisions"], traj.header["episode"]["id"]
    assert list(res.decided_at) == sim["decided_at"]  # at the same poses of the stream
    assert res.stopped and res.updates == len(traj.steps)  # stops at the last recorded pose
    assert res.found == sim["outcome"]["called_done"]
    assert res.steps == sim["outcome"]["steps"] - sim["outcome"]["called_done"]  # Done: no move


@pytest.mark.slow
@pytest.mark.parametrize("detector", sorted(DETECTORS))
@pytest.mark.parametrize("checkpoint", checkpoint_params(), indirect=True)
def test_navigator_decides_as_the_simulated_agent(checkpoint, detector, tmp_path):
    agent = load_agent(checkpoint)
    for ep in _episodes():
        traj = record_episode(agent, ep, DETECTORS[detector])
        path = write_trajectory(tmp_path / f"{ep.id}.jsonl", traj)  # through the file format
        _check(read_trajectory(path), navigator_for(read_trajectory(path), checkpoint))


@pytest.mark.slow
@pytest.mark.parametrize(
    "rule",
    [Reperception(), Reperception(2, 3, 2), Reperception(3, 3, 1)],
    ids=["off", "2-3-2", "3-3-1"],
)
@pytest.mark.parametrize("checkpoint", checkpoint_params()[:1], indirect=True)
def test_replay_with_clutter_and_reperception(checkpoint, rule):
    agent = load_agent(checkpoint)
    agent.reperception = rule
    starts = 0
    for ep in _episodes(3):
        world = load_world(ep.scene, CLUTTERED)
        start = world.graph.pose_id(ep.start)
        reports = [
            s
            for s in range(60)
            if Detector(world, None, episode_seed(s, ep.id))(start)[world.vocab.index(ep.target)]
        ]
        for seed in [0, 1, *reports[:1]]:  # and one whose start pose reports the target
            traj = record_episode(agent, ep, CLUTTERED, seed=seed)
            assert traj.header["reperception"]["confirm_views"] == rule.confirm_views
            starts += any(d.category == ep.target for d in traj.steps[0].detections)
            _check(traj, navigator_for(traj, checkpoint))
    assert starts >= 3  # episodes that start with a (false) report of the target


@pytest.mark.slow
@pytest.mark.parametrize("checkpoint", checkpoint_params()[:1], indirect=True)
def test_a_shifted_map_frame_gives_the_same_decisions(checkpoint):
    """A grid whose origin is not a multiple of the resolution: every coordinate shifted by the
    same offset, the same decisions."""
    from dataclasses import replace

    from loat_graph.runtime.trajectory import Trajectory, TrajectoryStep

    agent = load_agent(checkpoint)
    ep = _episodes(1)[0]
    traj = record_episode(agent, ep, DETECTORS["realistic"])
    dx, dz = 0.1, -0.07
    h = dict(traj.header)
    h["grid"] = {**h["grid"], "origin": [h["grid"]["origin"][0] + dx, h["grid"]["origin"][1] + dz]}
    h["landmarks"] = [{**m, "x": m["x"] + dx, "z": m["z"] + dz} for m in h["landmarks"]]
    steps = tuple(
        TrajectoryStep(
            replace(s.pose, x=s.pose.x + dx, z=s.pose.z + dz),
            tuple(replace(d, x=d.x + dx, z=d.z + dz) for d in s.detections),
        )
        for s in traj.steps
    )
    shifted = Trajectory(h, steps)
    nav = navigator_for(shifted, checkpoint)
    _check(shifted, nav)
    # The navigator's map is the simulator's: the same visibility of the recorded categories,
    # zones and anchors.
    graph, _ = agent.graphs.get(ep.scene)
    cols = graph.recorded
    world = load_world(ep.scene)
    assert (
        nav.map.world.visibility.categories[:, cols] == world.visibility.categories[:, cols]
    ).all()
    assert (nav.map.graph.pose_zone == graph.pose_zone).all()
    assert (nav.map.graph.anchor_pose == graph.anchor_pose).all()


def test_the_runtime_map_gets_the_scenes_target_prior(untrained):
    """``target_prior=pose_model``: the navigator's map, built from the landmarks alone, holds
    the same zone beliefs as the simulated scene's (the one function both call), not the room
    prior's frequencies."""
    import numpy as np

    from loat_graph.policy.graphs import SceneGraphs

    agent = load_agent(untrained["pose"])
    ep = _episodes()[0]
    nav = navigator_for(record_episode(agent, ep, DetectorConfig()), untrained["pose"])
    _, feats = agent.graphs.get(ep.scene)
    assert np.allclose(nav.map.prior, feats, atol=1e-5)
    assert not np.allclose(nav.map.prior, SceneGraphs().get(ep.scene)[1], atol=1e-3)


@pytest.mark.parametrize("walk_goal", ["pose_model", "near", "near_best"])
def test_the_runtime_walks_end_at_the_scenes_walk_goals(untrained, walk_goal):
    """``walk_goal=pose_model``, ``near`` and ``near_best``: the navigator's map gets the
    simulated scene's walks (the one function both call), its walks to zones end where the
    scene's do, and it takes the simulated agent's decisions on episodes whose walks differ from
    the anchor walks. ``pose_model``'s walks end at one goal per zone, and so do
    ``near_best``'s, in two legs; ``near``'s end moves with the start pose (its distance field
    is 0 at more than one pose of some zone)."""
    import numpy as np

    path = untrained["walk" if walk_goal == "pose_model" else walk_goal]
    agent = load_agent(path)
    assert agent.walk_goal == walk_goal
    differ = several = 0
    for ep in _episodes(8):
        traj = record_episode(agent, ep, DetectorConfig())
        agent.walk_goal = "anchor"
        anchored = record_episode(agent, ep, DetectorConfig())
        agent.walk_goal = walk_goal
        differ += len(traj.steps) != len(anchored.steps)
        nav = navigator_for(traj, path)
        g = nav.map.graph
        nav.reset(ep.target)
        want = agent.graphs.scene_walks(ep.scene, walk_goal).table(nav._target)
        assert (nav._rules.anchor_dist == want.dist).all()
        assert (want.moves is None) == (walk_goal == "pose_model")
        if want.moves is not None:
            assert (nav._rules.moves == want.moves).all()
        assert (nav._rules.legs is not None) == (walk_goal == "near_best")
        nxt = nav.map.world.graph.next_pose
        start = nav.map.world.graph.pose_id(ep.start)
        ends = np.array([nav._rules.end(z, start, nxt) for z in range(g.n_zones)])
        assert (ends != g.anchor_pose).any()
        for z in range(g.n_zones):  # each walk ends where its distance field is 0
            assert want.dist[z, ends[z]] == 0 and g.pose_zone[ends[z]] == z
            goals = np.flatnonzero(want.dist[z] == 0).tolist()
            if walk_goal != "near":
                assert goals == [agent.graphs.walk_goals(ep.scene, walk_goal)[z, nav._target]]
            several += len(goals) > 1
        _check(traj, navigator_for(traj, path))
    assert differ >= 2, differ
    assert (several > 0) == (walk_goal == "near"), several
