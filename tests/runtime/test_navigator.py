"""The runtime's contract with a robot: goals, stop, and bad input refused with a message that
names it, the navigator's state unchanged after a refused update."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.method import load_agent, load_method
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.paths import data_dir
from loat_graph.policy.checkpoint import read_checkpoint, save_checkpoint
from loat_graph.policy.model import ZonePolicy
from loat_graph.runtime import Detection, Navigator, RobotPose
from loat_graph.runtime.trajectory import navigator_for, record_episode


@pytest.fixture(scope="module")
def recorded(untrained):
    ep = load_episodes(suite_episode_file("small", "test"))[0]  # FloorPlan22, an Apple
    return record_episode(load_agent(untrained["loat"]), ep)


@pytest.fixture
def nav(recorded, untrained):
    nav = navigator_for(recorded, untrained["loat"])
    nav.reset(recorded.header["target"])
    nav.update(recorded.steps[0].pose, recorded.steps[0].detections)
    nav.next_goal()  # the first decision: from here next_goal() is the same until the goal
    return nav


def state(nav: Navigator) -> tuple:
    """Everything a refused update must leave as it was (next_goal() is idempotent here)."""
    obs = nav.observation()
    return (
        nav.pose,
        nav.steps,
        nav.decisions,
        nav.next_goal(),
        obs.features.tobytes(),
        obs.present.tobytes(),
        obs.visited.tobytes(),
        obs.valid.tobytes(),
        nav._hidden[0].numpy().tobytes(),
    )


def test_goals_follow_the_policy_and_stop_on_the_target(nav, recorded):
    goal = nav.next_goal()
    assert goal.kind in ("anchor", "search") and not goal.stop and goal.decisions == 1
    assert nav.next_goal() == goal  # no new decision until the goal is reached
    g = nav.map.graph
    if goal.kind == "anchor":
        assert nav.map.pose_id(goal.pose) == g.anchor_pose[goal.zone]
    here = nav.pose
    # A report of the target at a new pose: stop, found.
    step = RobotPose(here.x, here.z, here.yaw + 45.0, here.horizon)
    nav.update(step, [Detection(recorded.header["target"], here.x, here.z + 0.5)])
    stop = nav.next_goal()
    assert stop.stop and stop.found and stop.kind == "stop" and nav.steps == 1


def test_low_confidence_reports_are_ignored(recorded, untrained):
    nav = navigator_for(recorded, untrained["loat"], min_confidence=0.5)
    nav.reset(recorded.header["target"])
    p = recorded.steps[0].pose
    nav.update(p)
    nav.next_goal()
    nav.update(
        RobotPose(p.x, p.z, p.yaw + 45, p.horizon),
        [Detection(recorded.header["target"], p.x, p.z, confidence=0.2)],
    )
    assert not nav.next_goal().stop


def test_unknown_category_is_mapped_or_refused_with_a_log_line(nav, recorded, untrained, caplog):
    p = nav.pose
    with caplog.at_level(logging.WARNING, logger="loat_graph.runtime.inputs"):
        nav.update(RobotPose(p.x, p.z, p.yaw + 45, p.horizon), [("coffee mug", p.x, p.z, 0.9)])
    assert "unknown category 'coffee mug' mapped to" in caplog.text
    assert nav.online.seen[nav.vocab.index(nav.resolver._mapped["coffee mug"])]
    assert nav.resolver._mapped["coffee mug"] in ("Mug", "Cup")
    strict = navigator_for(recorded, untrained["loat"], unknown_categories="refuse")
    strict.reset(recorded.header["target"])
    strict.update(recorded.steps[0].pose)
    strict.next_goal()
    before = state(strict)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="loat_graph.runtime.inputs"):
        with pytest.raises(ValueError, match="detection 1: unknown category 'coffee mug'"):
            strict.update(
                RobotPose(p.x, p.z, p.yaw + 45, p.horizon),
                [("Mug", p.x, p.z, 1.0), ("coffee mug", p.x, p.z, 0.9)],
            )
    assert "refused" in caplog.text
    assert state(strict) == before
    with pytest.raises(ValueError, match="unknown_categories='guess'"):
        navigator_for(recorded, untrained["loat"], unknown_categories="guess")


@pytest.mark.parametrize(
    "pose, detections, message",
    [
        (
            (100.0, 100.0, 0.0),
            [],
            r"off the reachability grid; the nearest reachable cell .* m away",
        ),
        ((float("nan"), 0.0, 0.0), [], r"pose.x .* not a finite number"),
        ((0.0, float("inf"), 0.0), [], r"pose.z .* not a finite number"),
        ((0.0, 0.0), [], r"expected \(x, z, yaw\[, horizon\]\)"),
        (None, [], "expected a RobotPose"),
        ("here", [], "pose .here.: expected a RobotPose or"),
        ("POSE", [("Mug", float("nan"), 1.0, 1.0)], r"detection 0 \(Mug\) x: nan is not a finite"),
        ("POSE", [("Mug", 1.0, 1.0, float("inf"))], r"detection 0 \(Mug\) confidence"),
        ("POSE", [("Mug", 1.0, 1.0, 1.5)], r"detection 0 \(Mug\): confidence 1.5 outside"),
        ("POSE", [(3, 1.0, 1.0, 1.0)], "detection 0: category 3 is not a non-empty string"),
        ("POSE", [("Mug", 1.0)], r"detection 0 .* expected \(category, x, z"),
        ("POSE", "Mug", "detections 'Mug': expected a sequence"),
        ("POSE", ["Mug"], "detection 0 'Mug': expected a Detection"),
    ],
)
def test_bad_updates_are_refused_and_change_nothing(nav, pose, detections, message):
    here = nav.pose
    pose = RobotPose(here.x, here.z, here.yaw + 45.0) if pose == "POSE" else pose
    before = state(nav)
    with pytest.raises(ValueError, match=message):
        nav.update(pose, detections)
    assert state(nav) == before


def test_order_of_calls_is_checked(recorded, untrained):
    nav = navigator_for(recorded, untrained["loat"])
    with pytest.raises(RuntimeError, match="call reset"):
        nav.update((0.0, 0.0, 0.0))
    nav.reset("Apple")
    with pytest.raises(RuntimeError, match="call update"):
        nav.next_goal()
    with pytest.raises(ValueError, match="target: unknown category 'Spaceship'"):
        navigator_for(recorded, untrained["loat"], unknown_categories="refuse").reset("Spaceship")


def test_bad_maps_are_refused(recorded, untrained):
    grid, res, origin = recorded.grid()
    ck = untrained["loat"]
    with pytest.raises(ValueError, match="grid: no reachable cell in the 4 x 5 grid"):
        Navigator(np.zeros((4, 5), bool), res, origin, ck, "kitchen")
    with pytest.raises(ValueError, match="grid: expected a 2-D numpy bool array"):
        Navigator(grid.astype(np.int8), res, origin, ck, "kitchen")
    with pytest.raises(ValueError, match="resolution: 0.0 must be"):
        Navigator(grid, 0.0, origin, ck, "kitchen")
    with pytest.raises(ValueError, match="origin: .* two finite numbers"):
        Navigator(grid, res, (float("nan"), 0.0), ck, "kitchen")
    with pytest.raises(ValueError, match="room_type='garage'"):
        Navigator(grid, res, origin, ck, "garage")
    with pytest.raises(ValueError, match=r"landmark 0 \(Fridge\) y: inf"):
        Navigator(grid, res, origin, ck, "kitchen", landmarks=[("Fridge", 1.0, 1.0, np.inf)])
    with pytest.raises(ValueError, match=r"landmark 0 \(Fridge\): sizes must be > 0"):
        Navigator(grid, res, origin, ck, "kitchen", landmarks=[("Fridge", 1, 1, 1, 0, 1, 1)])


def test_checkpoints_that_cannot_drive_the_navigator_are_refused(recorded, untrained, tmp_path):
    grid, res, origin = recorded.grid()
    doc = read_checkpoint(untrained["loat"])
    cfg = RunConfig.from_dict(doc["config"])
    method = load_method(cfg)
    model = method.build_model()
    # Another vocabulary: 50 categories, or the right number with other embeddings.
    for name, emb in (
        ("short", model.embeddings[:50]),
        ("shuffled", model.embeddings[torch.randperm(len(model.embeddings))]),
    ):
        other = ZonePolicy(emb.clone(), torch.zeros(len(emb), len(emb)), affinity="none")
        path = save_checkpoint(
            tmp_path / f"{name}.pt",
            other,
            method.architecture(other),
            {**cfg.to_dict(), "policy": {**cfg.to_dict()["policy"], "affinity": "none"}},
            {},
        )
        with pytest.raises(ValueError, match="trained over another vocabulary"):
            Navigator(grid, res, origin, path, "kitchen")
    lowlevel = data_dir() / "checkpoints" / "savn.pt"
    if lowlevel.exists():
        with pytest.raises(ValueError, match="not a zone policy"):
            Navigator(grid, res, origin, lowlevel, "kitchen")
    with pytest.raises(FileNotFoundError):
        Navigator(grid, res, origin, tmp_path / "missing.pt", "kitchen")
