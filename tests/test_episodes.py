import gzip
import json

import pytest

from loat_graph.episodes import (
    EpisodeSampler,
    generate_episodes,
    load_episodes,
    save_episodes,
    suite_episode_file,
)
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import load_world
from loat_graph.suites import load_suite


@pytest.fixture(scope="module")
def test_worlds():
    return [load_world(s.name) for s in load_scenes(split="test")]


def test_generation_is_deterministic_and_stratified(test_worlds):
    bath = [w for w in test_worlds if w.scene.room_type == "bathroom"]
    a = generate_episodes(bath, ["Sink", "GarbageCan", "LightSwitch"], per_room_type=31, seed=5)
    b = generate_episodes(bath, ["Sink", "GarbageCan", "LightSwitch"], per_room_type=31, seed=5)
    assert a == b and len(a) == 31
    counts = {}
    for e in a:
        counts[(e.scene, e.target)] = counts.get((e.scene, e.target), 0) + 1
    assert max(counts.values()) - min(counts.values()) <= 1
    for e in a:
        w = load_world(e.scene)
        pid = w.graph.pose_id(e.start)
        assert not w.goal_mask(e.target)[pid] and w.distances(e.target)[pid] == e.shortest_path


@pytest.mark.parametrize(
    "suite,split", [("hoz22", "test"), ("hoz22", "val"), ("small", "test"), ("small", "val")]
)
def test_committed_episodes_agree_with_the_simulator(suite, split):
    eps = load_episodes(suite_episode_file(suite, split))
    assert len(eps) == 1000
    assert {e.room_type for e in eps} == {"kitchen", "living_room", "bedroom", "bathroom"}
    assert {e.scene for e in eps} <= {s.name for s in load_scenes(split=split)}
    s = load_suite(suite)
    assert {e.target for e in eps} <= set(s.targets_for(split))
    for e in eps[::25]:
        w = load_world(e.scene)
        assert w.distances(e.target)[w.graph.pose_id(e.start)] == e.shortest_path
    if suite == "small" and split == "test":
        assert any(not e.seen for e in eps) and all(
            e.seen == (e.target not in s.unseen) for e in eps
        )


def test_round_trip_and_bad_files(tmp_path, test_worlds):
    eps = generate_episodes(test_worlds[:2], ["Toaster", "Fridge"], per_room_type=4, seed=0)
    path = save_episodes(tmp_path / "e.json", eps, suite="custom")
    assert load_episodes(path) == eps
    doc = json.loads(path.read_text())
    del doc["episodes"][1]["start"]
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"episode #1 .*start"):
        load_episodes(path)
    other = tmp_path / "o.json.gz"
    with gzip.open(other, "wt") as f:
        json.dump({"format": "loat_graph.episodes", "version": 99, "episodes": []}, f)
    with pytest.raises(ValueError, match="version 99"):
        load_episodes(other)


def test_sampler_only_samples_eligible_pairs():
    worlds = [load_world("FloorPlan1"), load_world("FloorPlan201")]
    sampler = EpisodeSampler(worlds, ["Egg", "Toaster", "Sofa"], seed=0)
    pairs = {(w.scene.name, t) for w, t in sampler.pairs}
    assert pairs == {("FloorPlan1", "Toaster"), ("FloorPlan201", "Sofa")}
    for _ in range(10):
        w, t, start = sampler.sample()
        assert not w.goal_mask(t)[w.graph.pose_id(start)]


def test_duplicate_ids_and_missing_list_are_refused(tmp_path, test_worlds):
    eps = generate_episodes(test_worlds[:1], ["Toaster"], per_room_type=3, seed=0)
    path = save_episodes(tmp_path / "d.json", [eps[0], eps[1], eps[0]])
    with pytest.raises(ValueError, match=r"d\.json: duplicate episode ids \['kitchen-00000'\]"):
        load_episodes(path)
    path.write_text(json.dumps({"format": "loat_graph.episodes", "version": 1}))
    with pytest.raises(ValueError, match="key 'episodes' must be a list"):
        load_episodes(path)


def test_an_episode_the_simulator_disagrees_with_is_refused(tmp_path):
    import dataclasses

    from loat_graph.eval.agents import OracleAgent
    from loat_graph.eval.evaluate import run_episodes

    eps = load_episodes(suite_episode_file("hoz22", "test"))[:3]
    assert len(run_episodes(OracleAgent(), eps, progress=False)) == 3
    wrong = dataclasses.replace(eps[1], shortest_path=eps[1].shortest_path + 1)
    path = save_episodes(tmp_path / "w.json", [eps[0], wrong])
    with pytest.raises(
        ValueError,
        match=rf"episode {wrong.id}: file says shortest path "
        rf"{wrong.shortest_path}, the simulator computes "
        rf"{eps[1].shortest_path}",
    ):
        run_episodes(OracleAgent(), load_episodes(path), progress=False)
