"""Recorded episodes for the runtime: the poses and detections of a simulated episode as JSON
lines (``scripts/record_trajectory.py``), and their replay through a :class:`Navigator`
(``scripts/replay.py``), whose decisions must be the in-simulator agent's.

File format (one JSON document per line): the first line is ``{"format":
"loat_graph.trajectory", "version": 1, "header": {...}}`` with the episode, the map (grid cells,
resolution, origin, landmarks), the detector and the simulator's own decisions and outcome; every
further line is one pose the agent reached, in order, ``{"pose": [x, z, yaw, horizon],
"detections": [[category, x, z, confidence], ...]}`` (the start pose first; Done adds none).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from loat_graph.episodes import EpisodeSpec
from loat_graph.eval.evaluate import episode_seed
from loat_graph.io import atomic_write
from loat_graph.runtime.inputs import Detection, Landmark, RobotPose
from loat_graph.runtime.navigator import Navigator
from loat_graph.sim.env import Detector, GridNavEnv
from loat_graph.sim.grid import Action
from loat_graph.sim.visibility import DetectorConfig, hidden_instances
from loat_graph.sim.world import World, load_world

FORMAT = "loat_graph.trajectory"
VERSION = 1


@dataclass(frozen=True)
class TrajectoryStep:
    pose: RobotPose
    detections: tuple[Detection, ...]


@dataclass(frozen=True)
class Trajectory:
    """A recorded episode: ``header`` (see the module docstring) and the poses in order."""

    header: dict[str, Any]
    steps: tuple[TrajectoryStep, ...]

    def grid(self) -> tuple[np.ndarray, float, tuple[float, float]]:
        """(grid, resolution, origin) of the recorded scene's reachable cells."""
        g = self.header["grid"]
        cells = np.asarray(g["cells"], dtype=np.int64).reshape(-1, 2)
        arr = np.zeros(tuple(g["shape"]), dtype=bool)
        arr[cells[:, 0], cells[:, 1]] = True
        return arr, float(g["resolution"]), (float(g["origin"][0]), float(g["origin"][1]))

    def landmarks(self) -> list[Landmark]:
        return [Landmark(**m) for m in self.header["landmarks"]]


@dataclass(frozen=True)
class ReplayResult:
    """What a navigator did on a trajectory: its decisions, whether and where it stopped."""

    decisions: tuple[int, ...]
    decided_at: tuple[int, ...]  # index of each decision's pose among the poses fed
    found: bool
    stopped: bool
    updates: int  # poses fed before it stopped (all of them if it never did)
    steps: int


def map_landmarks(world: World, map_prior: str) -> list[Landmark]:
    """The objects of a scene a prior map gives the navigator, for the zone graph's map prior:
    non-pickupable ones (``landmarks``), all (``full``) or none; never ones hidden in closed
    containers (the simulator's detector cannot see them)."""
    if map_prior == "none":
        return []
    hidden = hidden_instances(world.scene)
    return [
        Landmark(o.type, o.aabb_center[0], o.aabb_center[2], o.aabb_center[1], *o.aabb_size)
        for o, h in zip(world.scene.objects, hidden, strict=True)
        if not h and (map_prior == "full" or not o.pickupable)
    ]


def _grid_header(world: World) -> dict[str, Any]:
    cells = np.asarray(world.scene.reachable, dtype=np.int64)
    lo = cells.min(0)
    gs = float(world.scene.grid_size)
    return {
        "resolution": gs,
        "origin": [float(lo[0] * gs), float(lo[1] * gs)],
        "shape": (cells.max(0) - lo + 1).tolist(),
        "cells": (cells - lo).tolist(),
    }


def _pose(world: World, pose_id: int) -> RobotPose:
    p = world.graph.pose(pose_id)
    return RobotPose(p.x, p.z, float(p.rotation), float(p.horizon))


def record_episode(
    agent: Any, episode: EpisodeSpec, detector: DetectorConfig | None = None, seed: int = 0
) -> Trajectory:
    """Run a zone agent on one episode (as ``loat-eval``: the same episode seed) and record
    every pose it reached with what the detector reported there."""
    detector = detector or DetectorConfig()
    if detector.miss_prob > 0 or detector.false_positive_prob > 0:
        raise ValueError(
            "record_episode: miss_prob/false_positive_prob draw from the episode's "
            "random stream at every call and cannot be replayed; use the noise "
            "model (detector=realistic)"
        )
    world = load_world(episode.scene, detector)
    s = episode_seed(seed, episode.id)
    env = GridNavEnv(world, episode.target, episode.start, seed=s)
    env.reset()
    agent.run_episode(env, s)
    trace = getattr(agent, "trace", None)
    if not trace:
        raise ValueError(
            f"record_episode: {type(agent).__name__} left no decision trace; "
            "record a zone agent (a checkpoint of the zone method or conf/agent/)"
        )
    poses = [trace[0]["path"][0]]
    decided_at = []
    for d in trace:
        decided_at.append(len(poses) - 1)
        poses += [d["path"][i + 1] for i, a in enumerate(d["actions"]) if a != Action.DONE]
    det = Detector(world, np.random.default_rng(s), s)
    steps = []
    for p in poses:
        reported = det(p)
        where = det.positions(p, reported)
        conf = det.report_probability(p)
        steps.append(
            TrajectoryStep(
                _pose(world, p),
                tuple(
                    Detection(
                        world.vocab[c], float(where[c, 0]), float(where[c, 1]), float(conf[c])
                    )
                    for c in np.flatnonzero(reported)
                ),
            )
        )
    settings = agent.graphs.settings
    header = {
        "episode": asdict(episode),
        "scene": episode.scene,
        "room_type": world.scene.room_type,
        "target": episode.target,
        "seed": seed,
        "episode_seed": s,
        "detector": asdict(detector),
        "max_steps": env.max_steps,
        "reperception": asdict(agent.reperception),
        "grid": _grid_header(world),
        "landmarks": [asdict(m) for m in map_landmarks(world, settings.map_prior)],
        "decisions": [int(d["zone"]) for d in trace],
        "decided_at": decided_at,  # index of each decision's pose in the pose lines
        "outcome": {
            "success": bool(env.success),
            "called_done": bool(env.called_done),
            "steps": int(env.steps),
        },
    }
    return Trajectory(header, tuple(steps))


def write_trajectory(path: str | Path, traj: Trajectory) -> Path:
    lines = [json.dumps({"format": FORMAT, "version": VERSION, "header": traj.header})]
    lines += [
        json.dumps(
            {
                "pose": [s.pose.x, s.pose.z, s.pose.yaw, s.pose.horizon],
                "detections": [[d.category, d.x, d.z, d.confidence] for d in s.detections],
            }
        )
        for s in traj.steps
    ]
    text = "\n".join(lines) + "\n"
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text))


def read_trajectory(path: str | Path) -> Trajectory:
    """A trajectory file; ``ValueError`` naming the file and line for anything else."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"trajectory {path} not found")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    try:
        docs = [json.loads(ln) for ln in lines]
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path}: line {exc.doc and lines.index(exc.doc) + 1}: not JSON ({exc.msg})"
        ) from None
    if not docs or not isinstance(docs[0], dict) or docs[0].get("format") != FORMAT:
        raise ValueError(f"{path}: line 1 is not a {FORMAT} header")
    if docs[0].get("version") != VERSION:
        raise ValueError(f"{path}: trajectory version {docs[0].get('version')}, expected {VERSION}")
    steps = []
    for i, d in enumerate(docs[1:], start=2):
        try:
            steps.append(
                TrajectoryStep(RobotPose(*d["pose"]), tuple(Detection(*x) for x in d["detections"]))
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{path}: line {i}: not a pose line ({exc})") from None
    return Trajectory(docs[0]["header"], tuple(steps))


def navigator_for(traj: Trajectory, checkpoint: str | Path, **kwargs: Any) -> Navigator:
    """A navigator on the trajectory's map, with its step limit and re-perception settings."""
    from loat_graph.sim.detector_confirm import Reperception

    grid, res, origin = traj.grid()
    kwargs.setdefault("max_steps", int(traj.header["max_steps"]))
    kwargs.setdefault("reperception", Reperception(**traj.header.get("reperception", {})))
    return Navigator(
        grid,
        res,
        origin,
        checkpoint,
        traj.header["room_type"],
        landmarks=traj.landmarks(),
        **kwargs,
    )


def replay(
    traj: Trajectory,
    nav: Navigator,
    steps: Sequence[TrajectoryStep] | None = None,
) -> ReplayResult:
    """Feed every pose to ``nav`` as a robot would: ``update`` then ``next_goal``, until it
    says stop."""
    nav.reset(traj.header["target"])
    goal = None
    fed = 0
    for step in traj.steps if steps is None else steps:
        nav.update(step.pose, step.detections)
        fed += 1
        goal = nav.next_goal()
        if goal.stop:
            break
    return ReplayResult(
        nav.decisions,
        nav.decided_at,
        bool(goal and goal.found),
        bool(goal and goal.stop),
        fed,
        nav.steps,
    )
