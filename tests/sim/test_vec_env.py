"""BatchGridNav agrees with GridNavEnv step for step (poses, rewards, detections, done), and its
training episodes have EpisodeSampler's distribution."""

import numpy as np

from loat_graph.episodes import EpisodeSampler
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import N_ACTIONS, Action
from loat_graph.sim.vec_env import BatchGridNav
from loat_graph.sim.world import load_world

SCENES = ("FloorPlan1", "FloorPlan203", "FloorPlan305", "FloorPlan412")
TARGETS = ("Fridge", "Television", "Laptop", "Towel", "Book", "Mug", "Sink", "Pillow")


def _worlds():
    return [load_world(s) for s in SCENES]


def test_steps_agree_with_grid_nav_env():
    worlds = _worlds()
    n = 24
    env = BatchGridNav(worlds, TARGETS, n, seed=3)
    assert len({w.scene.name for w, _ in env.pairs}) == len(SCENES)
    rng = np.random.default_rng(0)
    singles = []
    for i in range(n):
        w, t = env.pairs[int(rng.integers(len(env.pairs)))]
        start = int(rng.choice(EpisodeSampler([w], [t]).starts[0]))
        env.set_episode(i, w.scene.name, t, start)
        single = GridNavEnv(w, t, w.graph.pose(start))
        obs, info = single.reset()
        assert env.shortest[i] == info["shortest_path"]
        singles.append(single)
    detected = env.observe()
    # a third of the episodes never issue Done (they run to the step limit: truncation), the
    # rest issue it with probability 0.03 per step (successes come from Done where it sees)
    p_done = np.where(np.arange(n) % 3 == 0, 0.0, 0.03)
    live = np.ones(n, dtype=bool)
    seen = {"success": 0, "failed_done": 0, "truncated": 0}
    for _ in range(210):
        moves = rng.integers(0, Action.DONE, size=n)
        actions = np.where(rng.random(n) < p_done, Action.DONE, moves)
        for i in np.flatnonzero(live):  # a successful Done where the target is visible
            s = singles[i]
            if p_done[i] > 0 and s.goal[s.pose_id] and rng.random() < 0.5:
                actions[i] = Action.DONE
        for i in np.flatnonzero(live):
            assert np.array_equal(detected[i], singles[i]._obs()["detected"])
            assert env.local_pose()[i] == singles[i].pose_id
        detected, reward, terminated, truncated = env.step(actions)
        for i in np.flatnonzero(live).tolist():
            obs, r, term, trunc, info = singles[i].step(int(actions[i]))
            assert (reward[i], terminated[i], truncated[i]) == (r, term, trunc), i
            if term or trunc:
                live[i] = False
                assert env.last_success[i] == info["success"]
                assert env.last_steps[i] == info["steps"]
                assert env.last_shortest[i] == info["shortest_path"]
                kind = "truncated" if trunc else "success" if info["success"] else "failed_done"
                seen[kind] += 1
            else:
                assert np.array_equal(detected[i], obs["detected"])
                assert env.local_pose()[i] == obs["pose"]
        if not live.any():
            break
    assert not live.any()
    assert all(v > 0 for v in seen.values()), seen  # every way an episode ends was checked


def test_training_episodes_have_the_sampler_distribution():
    worlds = _worlds()
    env = BatchGridNav(worlds, TARGETS, 4000, seed=1)
    sampler = EpisodeSampler(worlds, TARGETS)
    assert [(w.scene.name, t) for w, t in env.pairs] == [
        (w.scene.name, t) for w, t in sampler.pairs
    ]
    env.reset()
    counts = np.bincount(env.pair, minlength=len(env.pairs)) / env.n
    assert np.allclose(counts, 1 / len(env.pairs), atol=0.02)  # pairs uniformly
    local = env.local_pose()
    for i in range(env.n):
        p = env.pair[i]
        assert local[i] in sampler.starts[p]  # a start that does not see the target
        assert env.shortest[i] == sampler.pairs[p][0].distances(sampler.pairs[p][1])[local[i]]
    # a seeded draw: the same seed, the same episodes
    again = BatchGridNav(worlds, TARGETS, 4000, seed=1)
    again.reset()
    assert np.array_equal(again.pose, env.pose)
    # finished environments are refilled by step, with fresh episodes
    _, _, terminated, _ = env.step(np.full(env.n, Action.DONE))
    assert terminated.all() and (env.steps == 0).all()
    assert not np.array_equal(env.pose, again.pose)
    assert N_ACTIONS == 6
