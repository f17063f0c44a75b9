"""The pose model and the ``pose_model`` target prior: the shipped models rank the poses of val
scenes, a train scene gets the model fit without it, the zone means are what every zone agent
(and the batched trainer, and the runtime's map) reads as the target prior, and bad settings are
refused naming the key."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from loat_graph.baselines.pose_belief import (
    build_pose_models,
    cached_zone_pose_belief,
    fold_assignment,
    load_pose_models,
    pose_probabilities,
    pose_views,
    zone_means,
    zone_pose_belief,
)
from loat_graph.baselines.potential import PotentialAgent, rank_auc
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import load_world
from tests.baselines.conftest import zone_env


@pytest.fixture(scope="module")
def val_scene():
    name = load_scenes(split="val")[0].name
    g, room = SceneGraphs().get(name)
    return g, room, load_world(name)


def test_shipped_models_rank_the_poses_that_see_the_target(val_scene):
    """On a val scene (never trained on) the full model ranks the poses that see each visible
    category above the others (0.5 would be chance); its inputs are the map's views only."""
    g, room, world = val_scene
    views = pose_views(g, world)
    assert not views[:, ~g.recorded].any()  # no category the map prior leaves out
    vis = world.visibility.categories
    cats = np.flatnonzero(vis.any(0) & ~g.recorded & (vis.mean(0) < 0.5))  # pickupables
    assert len(cats) >= 3
    model = load_pose_models().full
    p = pose_probabilities(model, g, room, views, cats)
    aucs = [rank_auc(p[i], vis[:, c]) for i, c in enumerate(cats)]
    assert np.mean(aucs) > 0.7, aucs


def test_train_scenes_get_the_model_fit_without_them():
    models = load_pose_models()
    folds = fold_assignment(len(models.fold_models))
    assert models.folds == folds and len(set(folds.values())) == len(models.fold_models) >= 2
    train = load_scenes(split="train")[0].name
    model, which = models.for_scene(train)
    assert model is models.fold_models[folds[train]] and which == f"fold{folds[train]}"
    assert models.for_scene(load_scenes(split="test")[0].name) == (models.full, "full")
    assert models.for_scene("runtime") == (models.full, "full")


def test_zone_belief_is_the_zone_mean_of_the_pose_probabilities(val_scene):
    g, room, world = val_scene
    model = load_pose_models().full
    belief = zone_pose_belief(model, g, room, world)
    assert belief.shape == g.features.shape and belief.dtype == np.float32
    assert ((belief >= 0) & (belief <= 1)).all()
    cats = np.array([0, 7, 50, len(g.vocab) - 1])
    p = pose_probabilities(model, g, room, pose_views(g, world), cats)
    for i, c in enumerate(cats):
        for z in range(g.n_zones):
            assert belief[z, c] == pytest.approx(p[i, g.pose_zone == z].mean(), abs=1e-6)
    assert np.allclose(zone_means(g, p), belief[:, cats].T, atol=1e-6)


def test_scene_graphs_serve_the_pose_belief_as_the_target_prior(
    val_scene, tmp_path, monkeypatch, caplog
):
    """``target_prior=pose_model``: the same graphs, the prior replaced by the cached zone
    belief; a damaged cache file is rebuilt with one warning and the same values."""
    monkeypatch.setattr("loat_graph.paths.cache_dir", lambda: tmp_path)  # this cache only
    g, room, world = val_scene
    pose = SceneGraphs(target_prior="pose_model")
    g2, feats = pose.get(g.scene)
    assert np.array_equal(g2.pose_zone, g.pose_zone)
    assert np.allclose(feats, zone_pose_belief(load_pose_models().full, g, room, world), atol=1e-6)
    assert not np.allclose(feats, room)
    (cached,) = (tmp_path / "pose_belief").glob(f"{g.scene}-*.npz")
    cached.write_bytes(b"not a numpy file")
    with caplog.at_level(logging.WARNING):
        again = cached_zone_pose_belief(g, room, world)
    assert "unusable" in caplog.text and np.array_equal(again, feats)
    assert np.array_equal(cached_zone_pose_belief(g, room, world), feats)  # now from the file


def test_walk_goals_are_each_zones_most_likely_pose(val_scene, tmp_path, monkeypatch, caplog):
    """``walk_goal=pose_model``: each zone's walk goal for a category is its pose of highest
    pose-model probability (ties: the anchor, then the lowest id); ``anchor`` gives the anchors
    for every category; a damaged cache file (bytes changed, still a valid table) is caught by
    its checksum and rebuilt with one warning."""
    from loat_graph.baselines.pose_belief import cached_pose_walk_goals, walk_goal_poses

    monkeypatch.setattr("loat_graph.paths.cache_dir", lambda: tmp_path)  # this cache only
    g, room, world = val_scene
    goals = SceneGraphs().walk_goals(g.scene, "pose_model")
    assert goals.shape == g.features.shape and goals.dtype == np.int64
    assert (g.pose_zone[goals] == np.arange(g.n_zones)[:, None]).all()
    cats = np.array([0, 7, 50, len(g.vocab) - 1])
    p = pose_probabilities(load_pose_models().full, g, room, pose_views(g, world), cats)
    for i, c in enumerate(cats):
        for z in range(g.n_zones):
            assert p[i, goals[z, c]] == p[i, g.pose_zone == z].max()
    assert (goals != np.asarray(g.anchor_pose)[:, None]).mean() > 0.5  # mostly not the anchors
    flat = np.zeros((2, g.n_poses))  # all tied: the anchors; one pose raised: that pose
    flat[1, int(np.flatnonzero(g.pose_zone == 0)[-1])] = 1.0
    tied = walk_goal_poses(g, flat)
    assert (tied[0] == g.anchor_pose).all() and tied[1, 0] == np.flatnonzero(g.pose_zone == 0)[-1]
    assert (SceneGraphs().walk_goals(g.scene) == np.asarray(g.anchor_pose)[:, None]).all()
    (cached,) = (tmp_path / "walk_goals").glob(f"{g.scene}-*.npz")
    with np.load(cached) as doc:
        bad = {k: doc[k] for k in doc.files}
    bad["goals"] = bad["goals"].copy()
    bad["goals"][0, 0] = g.anchor_pose[0] if goals[0, 0] != g.anchor_pose[0] else goals[0, 1]
    with cached.open("wb") as f:
        np.savez(f, **bad)
    with caplog.at_level(logging.WARNING):
        again = cached_pose_walk_goals(g, room, world)
    assert "walk-goal cache" in caplog.text and "checksum" in caplog.text
    assert np.array_equal(again, goals)
    with pytest.raises(ValueError, match="walk_goal='middle': expected one of anchor, pose_model"):
        SceneGraphs().walk_goals(g.scene, "middle")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"target_prior": "rooms"}, "expected one of room, pose_model"),
        ({"target_prior": "pose_model", "use_prior": False}, "needs use_prior=true"),
    ],
)
def test_bad_target_priors_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SceneGraphs(**kwargs)


def test_potential_agent_with_the_pose_belief_reads_the_target_prior():
    agent = PotentialAgent(belief="pose_model")
    assert agent.graphs.target_prior == "pose_model"
    ep = load_episodes(suite_episode_file("small", "val"))[0]
    _, zenv, obs = zone_env(agent, ep.scene, ep.target, ep.start)
    _, feats = agent.graphs.get(ep.scene)
    assert np.array_equal(obs.prior_target, feats[:, obs.target])
    assert np.array_equal(agent.probabilities(obs), obs.prior_target.astype(np.float64))
    assert PotentialAgent().graphs.target_prior == "room"
    with pytest.raises(ValueError, match="belief='pose'"):
        PotentialAgent(belief="pose")


def test_missing_or_foreign_model_files_are_refused_naming_them(tmp_path):
    with pytest.raises(FileNotFoundError, match="none.pt not found; build it with"):
        load_pose_models(tmp_path / "none.pt")
    from loat_graph.paths import data_dir

    potential = data_dir() / "potential" / "potential.pt"  # another model's format
    with pytest.raises(ValueError, match="potential.pt: not a loat_graph pose model file"):
        load_pose_models(potential)


def test_parallel_fits_give_the_sequential_models():
    """``--jobs 2`` fits the full and out-of-fold models in two processes: the same models as
    one after the other with one torch thread (tiny fits: 1 epoch, 2 poses per scene)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        one = build_pose_models(epochs=1, per_scene=2, n_folds=2, jobs=1)
    finally:
        torch.set_num_threads(threads)
    two = build_pose_models(epochs=1, per_scene=2, n_folds=2, jobs=2)
    assert one[2] == two[2] and len(two[1]) == 2
    for a, b in zip([one[0], *one[1]], [two[0], *two[1]], strict=True):
        for (k, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
            assert torch.equal(x, y), k
    assert two[3]["fold_val_pose_auc"] == one[3]["fold_val_pose_auc"] and two[3]["jobs"] == 2
    # the folds are fit without their scenes: not the full model
    assert not torch.equal(
        two[0].state_dict()["net.4.weight"], two[1][0].state_dict()["net.4.weight"]
    )


def test_fits_on_a_suite_leave_its_held_out_classes_out_of_every_model(tmp_path):
    """``--suite study_holdout`` fits the full and the out-of-fold models on that suite's seen
    classes only (fewer (scene, target) pairs than ``study``'s in each), and an unknown suite
    is refused before any fit, writing nothing."""
    from loat_graph.baselines.pose_belief import main

    study = build_pose_models(epochs=1, per_scene=2, n_folds=2)[3]
    held = build_pose_models(epochs=1, per_scene=2, n_folds=2, suite="study_holdout")[3]
    assert (study["suite"], held["suite"]) == ("study", "study_holdout")
    assert held["pairs_train"] < study["pairs_train"]
    assert all(
        h < s for h, s in zip(held["fold_pairs_train"], study["fold_pairs_train"], strict=True)
    )
    with pytest.raises(FileNotFoundError, match="nope"):
        main(["--suite", "nope", "--out", str(tmp_path / "x.pt")])
    assert not (tmp_path / "x.pt").exists()
