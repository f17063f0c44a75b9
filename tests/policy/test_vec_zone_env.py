"""The batched zone environment reproduces ZoneNavEnv decision for decision."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.utils import instantiate

from loat_graph.episodes import EpisodeSampler
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables
from loat_graph.policy.walks import BELIEF_WALKS
from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.scenes import load_scenes
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world
from loat_graph.suites import load_suite

SCENES = ("FloorPlan1", "FloorPlan201", "FloorPlan301", "FloorPlan401", "FloorPlan2")


DETECTORS = ("exact", "realistic", "harsh")


def detector_config(name: str) -> DetectorConfig:
    """conf/detector/NAME as loat-eval and loat-train build it."""
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        return instantiate(compose("eval", overrides=[f"detector={name}"]).detector)


@pytest.fixture(scope="module")
def graphs():
    return SceneGraphs()


def _tables(graphs, detector: str, walk_goal: str = "anchor"):
    names = {s.name for s in load_scenes()}
    cfg = detector_config(detector)
    worlds = [load_world(n, cfg) for n in SCENES if n in names]
    return worlds, ZoneTables(worlds, graphs, walk_goal=walk_goal)


@pytest.mark.parametrize(
    ("detector", "walk_goal"),
    [
        *((d, "anchor") for d in DETECTORS),
        ("exact", "pose_model"),
        ("realistic", "pose_model"),
        ("exact", "pose_model_ties"),
        ("exact", "near"),
        ("realistic", "near"),
        ("exact", "near_best"),
        ("realistic", "near_best"),
    ],
)
def test_matches_zone_env_on_random_choices(graphs, detector, walk_goal):
    """Random zone choices (re-choosing the current zone often, so local searches run) give the
    same poses, steps, rewards and inputs in both; with ``walk_goal=pose_model`` the walks end
    at per-target goals, most of them not the anchors; ``pose_model_ties`` and ``near`` walk
    their (K, P) move tables (``near``'s end pose moving with the agent's), ``near_best`` its two
    legs."""
    worlds, tables = _tables(graphs, detector, walk_goal)
    assert (tables.detections is None) == (detector == "exact")
    n = 48
    sampler = EpisodeSampler(worlds, load_suite("study").seen, seed=3)
    rng = np.random.default_rng(0)
    vec = VecZoneEnv(tables, n, step_gamma=0.9)
    ref, moved = [], 0
    for i in range(n):
        world, target, start = sampler.sample()
        seed = 1000 + i
        env = GridNavEnv(world, target, start, seed=seed)
        env.reset()
        graph, prior = graphs.get(world.scene.name)
        walks = None if walk_goal == "anchor" else graphs.scene_walks(world.scene.name, walk_goal)
        zenv = ZoneNavEnv(graph, prior, walks=walks)
        obs = zenv.reset(env)
        assert (zenv.rules.moves is not None) == (walk_goal in BELIEF_WALKS)
        assert (zenv.rules.legs is not None) == (walk_goal == "near_best")
        nxt, pid = world.graph.next_pose, env.pose_id
        ends = [zenv.rules.end(z, pid, nxt) for z in range(graph.n_zones)]
        moved += int((np.array(ends) != graph.anchor_pose).sum())
        vec.reset_one(
            i, world.scene.name, target, world.graph.pose_id(start), env.shortest_path, seed=seed
        )
        ref.append([env, zenv, obs])
    decisions = searches = differing = 0
    for _ in range(40):
        if all(r[2] is None for r in ref):
            break
        live = np.flatnonzero([r[2] is not None for r in ref])
        # The noise is there: reports that differ from the visibility table.
        differing += int((vec.detect(live) != tables.vis[vec.pose[live]]).sum())
        b = vec.batch()
        zones = np.zeros(n, np.int64)
        for i, (_env, zenv, obs) in enumerate(ref):
            if obs is None:
                continue
            one = zone_batch(obs, zenv.graph)
            for f in ("features", "present", "scalars", "adjacency", "valid", "target", "context"):
                np.testing.assert_allclose(
                    getattr(b, f)[i].numpy(),
                    getattr(one, f)[0].numpy(),
                    rtol=1e-6,
                    atol=1e-6,
                    err_msg=f,
                )
            # Prefer re-choosing the current zone now and then: local searches get exercised.
            if rng.random() < 0.4 and obs.valid[obs.agent_zone]:
                zones[i] = obs.agent_zone
            else:
                zones[i] = rng.choice(np.flatnonzero(obs.valid))
        active = np.array([r[2] is not None for r in ref])
        out = vec.step(zones, active)
        for i, r in enumerate(ref):
            if r[2] is None:
                continue
            env, zenv = r[0], r[1]
            searches += int(zenv._dist[zones[i]][env.pose_id] == 0)
            steps0 = env.steps
            obs, res = zenv.step(int(zones[i]))
            r[2] = obs
            decisions += 1
            assert out.steps[i] == res.steps == env.steps - steps0
            assert out.reward[i] == pytest.approx(res.reward)
            assert out.done[i] == res.done and out.success[i] == env.success
            assert vec.called_done[i] == env.called_done
            assert vec.pose[i] - tables.offset[vec.scene[i]] == env.pose_id
            # What the episode noted along the way, the last decision's included: the online
            # features, the categories seen and the cells reached.
            np.testing.assert_allclose(vec.feats[i], zenv.online.features, rtol=1e-6, atol=1e-6)
            assert np.array_equal(vec.seen[i], zenv.online.seen)
            n_cells = len(zenv.visited_cells)
            assert np.array_equal(vec.visited_cells[i, :n_cells], zenv.visited_cells)
            r_j = np.full(res.steps, -0.01)
            if res.success:
                r_j[-1] = 5.0
            assert out.discounted_reward[i] == pytest.approx(
                (0.9 ** np.arange(res.steps) * r_j).sum()
            )
    assert decisions > 100 and searches > 10
    assert (moved > n * 2) == (walk_goal != "anchor"), moved  # goals away from the anchors
    assert (differing > 0) == (detector != "exact")
    false_dones = sum(r[0].called_done and not r[0].success for r in ref)
    assert (false_dones > 0) == (detector != "exact"), false_dones  # Dones on false reports


def test_cell_distance_cache_is_checked_and_rebuilt(tmp_path, monkeypatch, caplog):
    from loat_graph.policy import vec_zone_env

    monkeypatch.setenv("LOAT_GRAPH_CACHE", str(tmp_path))
    monkeypatch.setattr(vec_zone_env, "_CELL_DIST", {})
    world = load_world("FloorPlan1")
    good = vec_zone_env.cell_distances(world).copy()
    path = next((tmp_path / "cell_dist").glob("*.npz"))
    with np.load(path) as doc:
        sha = str(doc["sha256"])
    np.savez(open(path, "wb"), dist=np.zeros_like(good), sha256=np.array(sha))  # zeroed content
    monkeypatch.setattr(vec_zone_env, "_CELL_DIST", {})
    with caplog.at_level("WARNING"):
        again = vec_zone_env.cell_distances(world)
    assert np.array_equal(again, good)
    assert "rebuilding" in caplog.text
    path.write_bytes(b"garbage")  # unreadable
    monkeypatch.setattr(vec_zone_env, "_CELL_DIST", {})
    assert np.array_equal(vec_zone_env.cell_distances(world), good)


def test_episodes_started_together_observe_as_one_at_a_time(graphs):
    """``reset_one(observe=False)`` and one ``observe_started`` over the new episodes (the
    trainer's refill) leave every episode as ``reset_one`` alone does, and the episodes then
    run the same, bit for bit (the realistic detector, whose noise is keyed per episode)."""
    worlds, tables = _tables(graphs, "realistic", "pose_model")
    n = 24
    sampler = EpisodeSampler(worlds, load_suite("study").seen, seed=5)
    one, together = VecZoneEnv(tables, n, seed=1), VecZoneEnv(tables, n, seed=1)
    for i in range(n):
        world, target, start = sampler.sample()
        args = (i, world.scene.name, target, world.graph.pose_id(start), 10)
        one.reset_one(*args)
        together.reset_one(*args, observe=False)
    together.observe_started(np.arange(n))
    fields = ("feats", "seen", "visited", "visited_cells", "pose", "steps", "done", "success")
    rng = np.random.default_rng(0)
    for _ in range(6):
        for f in fields:
            assert np.array_equal(getattr(one, f), getattr(together, f)), f
        valid = one.valid()
        zones = np.array([rng.choice(np.flatnonzero(v)) for v in valid])
        a, b = one.step(zones), together.step(zones)
        assert np.array_equal(a.discounted_reward, b.discounted_reward)
    assert one.steps.sum() > 0 and one.feats.any()
