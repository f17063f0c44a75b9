"""A user's own suite (a YAML file, or a config group on hydra.searchpath), scene file
(``scenes=FILE``) and zone graphs (``graphs=DIR``), as docs/episodes.md, docs/scenes.md and
docs/graphs.md describe them."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from loat_graph import suites
from loat_graph.cli.overrides import rewrite_overrides
from loat_graph.episodes import (
    GENERATED_PER_ROOM_TYPE,
    GENERATED_SEEDS,
    committed_episode_file,
    generate_episodes,
    load_episodes,
    suite_episode_file,
)
from loat_graph.graph import ZoneSettings
from loat_graph.io import atomic_write_json, read_json
from loat_graph.paths import cache_dir
from loat_graph.policy.graphs import SceneGraphs, open_graph_dir, use_graphs
from loat_graph.scenes import (
    data_scene_file,
    default_scene_file,
    load_scenes,
    scene_file_setting,
    use_scene_file,
)
from loat_graph.sim.world import load_world
from loat_graph.suites import Suite, load_suite, register_suite

ROOT = Path(__file__).resolve().parents[1]
SUITE_YAML = "name: mine\ntargets: [Toaster, Fridge, Bed]\nunseen: [Bed]\n"
MINE = Suite("mine", ("Toaster", "Fridge", "Bed"), ("Bed",))
#: Two iTHOR rooms under names of the user's own, with splits of their own.
RENAMED = {"FloorPlan1": ("MyKitchenA", "train"), "FloorPlan22": ("MyKitchenB", "test")}


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    """An empty cache folder that shares the usual visibility tables (keyed by content)."""
    visibility = cache_dir() / "visibility"
    visibility.mkdir(parents=True, exist_ok=True)
    fresh = tmp_path / "cache"
    fresh.mkdir()
    (fresh / "visibility").symlink_to(visibility)
    monkeypatch.setenv("LOAT_GRAPH_CACHE", str(fresh))
    return fresh


def renamed_scene_file(path: Path, renamed: dict[str, tuple[str, str]]) -> Path:
    """A scene file of the iTHOR rooms in ``renamed`` (name -> (new name, split))."""
    doc = read_json(data_scene_file())
    doc["scenes"] = [
        dict(s, name=renamed[s["name"]][0], split=renamed[s["name"]][1])
        for s in doc["scenes"]
        if s["name"] in renamed
    ]
    return atomic_write_json(path, doc, indent=None)


@pytest.fixture
def my_scenes(tmp_path) -> Path:
    return renamed_scene_file(tmp_path / "my_scenes.json", RENAMED)


def cli(module: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", f"loat_graph.cli.{module}", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=os.environ.copy(),
        cwd=cwd,
    )


# -- user suites ------------------------------------------------------------------------------


def test_generated_episodes_are_the_protocols_and_cached(cache, caplog) -> None:
    caplog.set_level(logging.INFO, logger="loat_graph.episodes")
    path = suite_episode_file(MINE, "test")
    assert path.parent == cache / "episodes" and path.name.startswith("mine_test-")
    assert "suite mine has no committed test episodes" in caplog.text
    worlds = [load_world(s.name) for s in load_scenes(split="test")]
    expected = generate_episodes(
        worlds,
        MINE.targets,
        MINE.unseen,
        per_room_type=GENERATED_PER_ROOM_TYPE,
        seed=GENERATED_SEEDS["test"],
    )
    assert load_episodes(path) == expected
    assert any(not e.seen for e in expected)  # Bed, unseen, is a test target
    meta = read_json(path)
    assert meta["suite_content"] == MINE.content() and meta["seed"] == GENERATED_SEEDS["test"]
    # second use: the cached file, not generated again
    caplog.clear()
    mtime = path.stat().st_mtime_ns
    assert suite_episode_file(MINE, "test") == path and path.stat().st_mtime_ns == mtime
    assert "generated" not in caplog.text
    # val uses the seen targets only
    val = load_episodes(suite_episode_file(MINE, "val"))
    assert {e.target for e in val} <= {"Toaster", "Fridge"}


def test_committed_files_only_for_shipped_suites_on_the_data_scene_file(
    cache, my_scenes, monkeypatch
) -> None:
    small = committed_episode_file("small", "test")
    assert suite_episode_file("small", "test") == small
    assert suite_episode_file(load_suite("small"), "test") == small
    # a user's suite that reuses a shipped name gets episodes of its own targets, also when it
    # is registered (as the CLIs do) and looked up by name (as the trainer does)
    impostor = suite_episode_file(Suite("small", ("Toaster",)), "test")
    assert impostor != small and {e.target for e in load_episodes(impostor)} == {"Toaster"}
    monkeypatch.setattr(suites, "_REGISTERED", {})
    register_suite(Suite("small", ("Toaster",)))
    assert suite_episode_file("small", "test") == impostor
    monkeypatch.setattr(suites, "_REGISTERED", {})
    # another scene file: generated on its scenes, even for a shipped suite
    with use_scene_file(my_scenes):
        path = suite_episode_file("hoz22", "test")
        assert path.parent == cache / "episodes"
        assert {e.scene for e in load_episodes(path)} == {"MyKitchenB"}
    assert suite_episode_file("hoz22", "test") == committed_episode_file("hoz22", "test")


def test_a_suite_file_on_the_command_line_composes_like_a_shipped_one(tmp_path) -> None:
    (tmp_path / "mine.yaml").write_text(SUITE_YAML)
    overrides = rewrite_overrides([f"suite={tmp_path / 'mine.yaml'}", "agent=llm_greedy"])
    assert overrides[0].startswith("suite=file_mine_") and overrides[1] == "agent=llm_greedy"
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        cfg = compose("eval", overrides=overrides)
    assert dict(cfg.suite) == {"name": "mine", "targets": list(MINE.targets), "unseen": ["Bed"]}
    with pytest.raises(FileNotFoundError, match="suite=.*nope.yaml: no such suite file"):
        rewrite_overrides([f"suite={tmp_path / 'nope.yaml'}"])
    (tmp_path / "bad.yaml").write_text("name: bad\ntargets: [Mug]\nunseen: [Apple]\n")
    with pytest.raises(ValueError, match="unseen categories \\['Apple'\\] are not in 'targets'"):
        rewrite_overrides([f"suite={tmp_path / 'bad.yaml'}"])


@pytest.mark.slow
def test_loat_eval_on_a_user_suite_file_and_on_hydra_searchpath(tmp_path, cache) -> None:
    (tmp_path / "mine.yaml").write_text(SUITE_YAML)
    (tmp_path / "conf" / "suite").mkdir(parents=True)
    (tmp_path / "conf" / "suite" / "mine.yaml").write_text(SUITE_YAML)
    common = ("agent=llm_greedy", "split=test", "limit=20", "n_boot=0", "progress=false")
    by_file = cli("evaluate", f"suite={tmp_path / 'mine.yaml'}", *common)
    assert by_file.returncode == 0, by_file.stderr
    assert "suite mine has no committed test episodes" in by_file.stdout + by_file.stderr
    row = next(line for line in by_file.stdout.splitlines() if "| LLMGreedyAgent |" in line)
    assert row.startswith("| LLMGreedyAgent | 20 |")
    on_path = cli(
        "evaluate", f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "suite=mine", *common
    )
    assert on_path.returncode == 0, on_path.stderr
    assert "generated" not in on_path.stdout + on_path.stderr  # same suite, same cached file
    assert row in on_path.stdout


@pytest.mark.slow
def test_the_trainer_finds_a_user_suite_and_its_generated_val_episodes(tmp_path, cache) -> None:
    from loat_graph.a3c.trainer import setup
    from loat_graph.cli.train import run_config

    (tmp_path / "mine.yaml").write_text(SUITE_YAML)
    overrides = rewrite_overrides(
        [f"suite={tmp_path / 'mine.yaml'}", "experiment=hoz", "debug=tiny", "name=x"]
    )
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    rc = run_config(cfg)
    assert rc.suite == "mine" and load_suite("mine") == MINE
    s = setup(rc)
    assert s.targets == ("Toaster", "Fridge")
    assert len(s.val_episodes) == 24 and {e.target for e in s.val_episodes} <= set(s.targets)
    assert {e.scene for e in s.val_episodes} <= {x.name for x in load_scenes(split="val")}


# -- scenes=FILE ------------------------------------------------------------------------------

BAD_SCENES = {"format": "loat_graph.scenes", "version": 1, "grid_size": 0.25, "scenes": [{}]}


@pytest.mark.slow
@pytest.mark.parametrize(
    "module,args",
    [
        ("evaluate", ("agent=random", "progress=false")),
        ("build_graphs", ("progress=false",)),
        ("train", ("experiment=hoz", "debug=tiny")),
    ],
)
def test_scenes_setting_with_a_malformed_file_is_one_clear_error(tmp_path, module, args) -> None:
    bad = atomic_write_json(tmp_path / "bad_scenes.json", BAD_SCENES)
    p = cli(module, f"scenes={bad}", *args, cwd=tmp_path)  # writes nothing: fails first
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert str(bad) in lines[0] and "invalid scene data at key 'scenes/0'" in lines[0]
    missing = cli(module, f"scenes={tmp_path / 'nope.json'}", *args, cwd=tmp_path)
    assert missing.returncode == 2 and "nope.json: no such scene file" in missing.stderr


def test_scenes_setting_wins_over_loat_graph_data(tmp_path, monkeypatch, my_scenes) -> None:
    assert scene_file_setting("ithor") is None and scene_file_setting(None) is None
    data = tmp_path / "data"
    (data / "scenes").mkdir(parents=True)
    (data / "scenes" / "ithor.json.gz").write_bytes(data_scene_file().read_bytes())
    monkeypatch.setenv("LOAT_GRAPH_DATA", str(data))
    assert default_scene_file() == data / "scenes" / "ithor.json.gz"
    with use_scene_file(scene_file_setting(str(my_scenes))):
        assert default_scene_file() == my_scenes
        assert [s.name for s in load_scenes()] == ["MyKitchenA", "MyKitchenB"]
        assert load_world("MyKitchenB").scene.split == "test"
    assert default_scene_file() == data / "scenes" / "ithor.json.gz"


@pytest.mark.slow
def test_make_episodes_scene_file_and_id_prefix(tmp_path, cache, my_scenes) -> None:
    (tmp_path / "mine.yaml").write_text(SUITE_YAML)
    out = tmp_path / "mine_test.json.gz"
    script = str(ROOT / "scripts" / "make_episodes.py")
    p = subprocess.run(
        [sys.executable, script, "--suite", str(tmp_path / "mine.yaml"), "--split", "test"]
        + ["--scenes", str(my_scenes), "--id-prefix", "mine-", "--per-room-type", "20"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    eps = load_episodes(out)
    assert len(eps) == 20 and all(e.id.startswith("mine-kitchen-") for e in eps)
    assert {e.scene for e in eps} == {"MyKitchenB"}
    names = subprocess.run(
        [sys.executable, script, "--targets", "Toaster", "--scenes", "FloorPlan22"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert names.returncode == 2 and "scene names go to --names" in names.stderr


# -- graphs=DIR -------------------------------------------------------------------------------


def build_graphs(out: Path, scenes: Path, *extra: str) -> dict:
    from loat_graph.cli.build_graphs import run

    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        cfg = compose(
            "build_graphs", overrides=[f"out={out}", f"scenes={scenes}", "progress=false", *extra]
        )
    return run(cfg)


def test_graphs_dir_is_read_and_refused_with_the_reason(tmp_path, cache, my_scenes) -> None:
    out = tmp_path / "graphs"
    summary = build_graphs(out, my_scenes)
    assert summary["scene_file"] == str(my_scenes) and len(summary["settings_digest"]) == 16
    with use_scene_file(my_scenes):
        built = SceneGraphs(ZoneSettings()).graph("MyKitchenB")
        with use_graphs(out, ZoneSettings()):
            read = SceneGraphs(ZoneSettings()).graph("MyKitchenB")
            assert (read.pose_zone == built.pose_zone).all()
            assert (read.features == built.features).all() and read.settings == built.settings
            with pytest.raises(ValueError, match="n_zones=8 there, 4 here"):
                SceneGraphs(ZoneSettings(n_zones=4)).graph("MyKitchenB")
        with pytest.raises(ValueError, match="map_prior='landmarks' there, 'full' here"):
            with use_graphs(out, ZoneSettings(map_prior="full")):
                pass
    with pytest.raises(ValueError, match="built from another scene file"):
        open_graph_dir(out)  # the data folder's scene file is in use here
    doc = read_json(out / "summary.json")
    del doc["settings_digest"]
    atomic_write_json(out / "summary.json", doc)
    with use_scene_file(my_scenes), pytest.raises(ValueError, match="older loat-build-graphs"):
        open_graph_dir(out)


@pytest.mark.slow
def test_loat_eval_with_scenes_and_graphs(tmp_path, cache, my_scenes) -> None:
    (tmp_path / "mine.yaml").write_text(SUITE_YAML)
    build_graphs(tmp_path / "graphs", my_scenes)
    res = tmp_path / "res.json"
    common = (f"suite={tmp_path / 'mine.yaml'}", "agent=llm_greedy", "split=test", "n_boot=0")
    p = cli(
        "evaluate",
        *common,
        f"scenes={my_scenes}",
        f"graphs={tmp_path / 'graphs'}",
        "limit=30",
        "progress=false",
        f"output={res}",
    )
    assert p.returncode == 0, p.stderr
    doc = json.loads(res.read_text())
    assert doc["scene_file"] == str(my_scenes) and doc["n"] == 30
    assert {e["scene"] for e in doc["episodes"]} == {"MyKitchenB"}
    wrong = cli("evaluate", *common, f"graphs={tmp_path / 'graphs'}", "progress=false")
    assert wrong.returncode == 2 and "built from another scene file" in wrong.stderr


# -- Ray actors (fresh processes) get the driver's choices ----------------------------------------


@pytest.mark.slow
def test_ray_actors_train_on_the_users_scenes_suite_and_graphs(
    tmp_path, cache, monkeypatch
) -> None:
    """Forked workers inherit scenes=, graphs= and suite=FILE with the parent's memory; a Ray
    actor does not, so the driver sends a UserData snapshot. Without it the actor below samples
    the data folder's 80 train rooms and cannot find the suite ``mine``."""
    ray = pytest.importorskip("ray")
    from loat_graph.a3c import ray_backend, trainer
    from loat_graph.a3c.config import A3CConfig, RunConfig
    from loat_graph.a3c.user_data import UserData

    renamed = {**RENAMED, "FloorPlan2": ("MyKitchenC", "val")}  # training validates on val
    my_scenes = renamed_scene_file(tmp_path / "my_scenes.json", renamed)
    monkeypatch.setattr(suites, "_REGISTERED", {})
    register_suite(MINE)
    graphs = tmp_path / "graphs"
    build_graphs(graphs, my_scenes)
    cfg = RunConfig(
        name="t",
        out_dir=str(tmp_path / "run"),
        suite="mine",
        val_episodes=2,
        eval_every=10**9,
        checkpoint_every=10**9,
        progress=False,
        algo=A3CConfig(backend="ray", workers=1, total_decisions=20),
    )
    with use_scene_file(my_scenes):
        with use_graphs(graphs, cfg.graph):
            snapshot = UserData.current()
            assert snapshot == UserData(my_scenes, graphs, (MINE,))
            ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
            try:
                s = trainer.setup(cfg)
                trainer.prepare_model(s)
                actor = ray.remote(ray_backend._WorkerActor).remote(
                    0, cfg, ray_backend._pack(s.model.state_dict()), snapshot
                )
                assert ray.get(actor.scene_names.remote()) == ("MyKitchenA",)
                ray.kill(actor)
                out = trainer.train(cfg)  # the backend's own actors, end to end
            finally:
                ray.shutdown()
    assert out["decisions"] >= 20
