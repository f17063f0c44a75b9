"""``Navigator``: a trained zone policy driven by a robot's own map, poses and detections.

The robot gives a 2-D reachability grid (and optionally prior-map landmarks) once, then at every
step ``update(pose, detections)`` and ``next_goal()``. The navigator builds the zone graph the
benchmark builds (:class:`~loat_graph.runtime.map.RuntimeMap`), updates it online as
``ZoneNavEnv`` does, runs the policy with its recurrent state when a goal is reached, and applies
the controller's rules to the poses it is told about: Done at the first (or, with re-perception,
a confirmed) report of the target, a full turn after a local search, the neighbouring views
looked from before a report is trusted. Fed the poses and detections of a simulated episode, it
takes the same decisions as the in-simulator agent (``tests/runtime/test_replay.py``).
No ROS dependency; docs/runtime.md shows how a ROS 2 node wraps it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from loat_graph.graph import OnlineZoneGraph
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.zone_env import ZoneObs, ZoneRules, zone_cells
from loat_graph.runtime.inputs import (
    CategoryResolver,
    Detection,
    Landmark,
    RobotPose,
    as_detection,
    as_landmark,
    as_pose,
)
from loat_graph.runtime.map import RuntimeMap
from loat_graph.scenes import vocabulary
from loat_graph.sim.controller import greedy_action
from loat_graph.sim.detector_confirm import (
    ConfirmState,
    Reperception,
    probe_action,
    report_side,
)
from loat_graph.sim.grid import HORIZONS, N_HEADINGS, POSES_PER_CELL, Action
from loat_graph.sim.paths import distance_to_goals
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import max_steps_for

log = logging.getLogger(__name__)

#: RotateRight steps of the full turn after a local search (and after an anchor with look_around).
TURN_STEPS = 8


@dataclass(frozen=True)
class Goal:
    """What the robot should do next.

    Attributes:
        zone: the zone of the current decision (-1 before the first).
        pose: the pose to reach next, map frame: the zone's anchor, the nearest unvisited cell
            of a zone being searched, the next 45-degree turn of a look-around, or a view to
            look again from (``kind``); the current pose when stopping.
        kind: ``anchor``, ``search``, ``look_around``, ``turn``, ``probe`` or ``stop``.
        stop: stop here: with ``found`` the target is in view (the benchmark's Done); without,
            the step budget is spent.
        found: the target is reported (and confirmed, with re-perception) at the current pose.
        decisions: decisions taken so far.
    """

    zone: int
    pose: RobotPose
    kind: str
    stop: bool
    found: bool
    decisions: int


@dataclass
class _Walk:
    """The current decision: walk to a goal set (``dist`` 0), then maybe turn; or one turn."""

    zone: int
    kind: str  # anchor | search | turn
    dist: np.ndarray | None  # (P,) actions to the goal set (walks)
    end: int  # pose id the walk ends at (reported as the goal)
    spin: bool  # turn a full circle on arrival
    spin_left: int | None = None  # RotateRight steps left once turning
    then: list[tuple[np.ndarray, int]] = field(default_factory=list)  # legs after this (dist, end)


@dataclass
class _Probe:
    side: int
    k: int
    expected: int
    at_start: bool


def _zone_policy_agent(checkpoint: str | Path) -> PolicyAgent:
    from loat_graph.a3c.method import load_agent

    agent = load_agent(checkpoint)
    if not isinstance(agent, PolicyAgent):
        raise ValueError(
            f"checkpoint {checkpoint}: not a zone policy ({type(agent).__name__}); "
            "the Navigator runs checkpoints of the zone method"
        )
    return agent


class Navigator:
    """Runs a zone-policy checkpoint on a robot's map.

    Args:
        grid: (X, Z) numpy bool array, True where the robot can stand; cell ``[i, j]`` lies at
            ``origin + (i, j) * resolution`` metres.
        resolution: metres per cell (the benchmark's is 0.25: moves, the detector's range and
            the zones are in metres, so a finer grid makes longer walks).
        origin: (x, z) metres of cell [0, 0].
        checkpoint: a zone-policy checkpoint (``loat-train``).
        room_type: ``kitchen``, ``living_room``, ``bedroom`` or ``bathroom`` (the prior and the
            step budget).
        landmarks: objects of a prior map (:class:`Landmark` or (category, x, z[, y, sx, sy, sz])).
        unknown_categories: ``map`` (default: to the nearest known category by the checkpoint's
            text encoder) or ``refuse`` (a ``ValueError``); logged either way.
        min_confidence: detections below this confidence are ignored (default 0).
        max_steps: step budget in actions (default: the benchmark's for the room type).
        reperception: confirmation before Done and forgetting (default: the checkpoint agent's,
            i.e. off).
        snap_distance: how far (metres) a pose may lie from a reachable cell (default one cell).
    """

    def __init__(
        self,
        grid: np.ndarray,
        resolution: float,
        origin: Sequence[float],
        checkpoint: str | Path,
        room_type: str,
        landmarks: Sequence[Landmark | Sequence] = (),
        unknown_categories: str = "map",
        min_confidence: float = 0.0,
        max_steps: int | None = None,
        reperception: Reperception | None = None,
        snap_distance: float | None = None,
    ) -> None:
        from loat_graph.affinity import CachedEncoder
        from loat_graph.policy.checkpoint import read_checkpoint

        if not 0.0 <= float(min_confidence) <= 1.0:
            raise ValueError(f"min_confidence={min_confidence!r} must be in [0, 1]")
        self.min_confidence = float(min_confidence)
        agent = _zone_policy_agent(checkpoint)
        self.policy = agent.policy.eval()
        vocab = vocabulary()
        text_model = (
            read_checkpoint(checkpoint)["config"]
            .get("policy", {})
            .get("text_model", "all-MiniLM-L6-v2")
        )
        encoder = CachedEncoder(text_model)
        emb = self.policy.embeddings.detach().cpu().numpy()
        if emb.shape[0] != len(vocab) or not np.allclose(
            emb, encoder.embed(list(vocab)), atol=1e-4
        ):
            raise ValueError(
                f"checkpoint {checkpoint}: trained over another vocabulary ("
                f"{emb.shape[0]} category embeddings that are not {text_model}'s "
                f"of this package's {len(vocab)} categories); use a checkpoint "
                "trained with this scene file's vocabulary"
            )
        self.vocab = vocab
        self.resolver = CategoryResolver(vocab, emb, encoder, unknown_categories)
        marks = [as_landmark(m, i) for i, m in enumerate(landmarks)]
        marks = [
            Landmark(
                vocab[self.resolver.resolve(m.category, f"landmark {i}")],
                m.x,
                m.z,
                m.y,
                m.size_x,
                m.size_y,
                m.size_z,
            )
            for i, m in enumerate(marks)
        ]
        settings = agent.graphs.settings
        prior = (
            agent.graphs.priors()[room_type]
            if agent.graphs.use_prior and room_type in agent.graphs.priors()
            else None
        )
        self.detector = DetectorConfig()
        self.map = RuntimeMap(
            grid,
            resolution,
            origin,
            marks,
            vocab,
            room_type,
            settings,
            prior,
            self.detector,
            snap_distance,
        )
        # where walks to zones end (the run's ``walk_goal``) and the zones' target prior as the
        # agent's scenes get them (``target_prior``), from this map and its matched room prior
        self.walk_goal = agent.walk_goal
        self._walks = None
        if self.walk_goal != "anchor":
            self._walks = agent.graphs.walks_of(
                self.map.graph, self.map.prior, self.map.world, self.walk_goal, cache=False
            )
        self.map.prior = agent.graphs.target_features(
            self.map.graph, self.map.prior, self.map.world, cache=False
        )
        self.look_around = bool(agent.look_around)
        self.rule = reperception or agent.reperception
        self.max_steps = int(max_steps) if max_steps is not None else max_steps_for(room_type)
        if self.max_steps < 1:
            raise ValueError(f"max_steps={max_steps!r} must be >= 1")
        g = self.map.graph
        self._next = self.map.world.graph.next_pose
        self._reverse = self.map.world.reverse
        self._rules = ZoneRules(g, self.map.anchor_dist, zone_cells(g))  # the env's rules
        self._target: int | None = None

    # -- episode ------------------------------------------------------------------------------
    def reset(self, target: str) -> None:
        """Start a search for ``target`` (unknown names as ``unknown_categories`` says)."""
        t = self.resolver.resolve(target, "target")
        g = self.map.graph
        self._target = t
        if self._walks is not None:  # the env's rules for this target's walks
            self._rules = ZoneRules.of(g, self._walks.table(t), self._rules.zone_cells)
        self.online = OnlineZoneGraph(
            g,
            forget_after=self.rule.forget_after,
            view_range=self.detector.max_distance,
            hfov=self.detector.hfov,
        )
        self._confirm = ConfirmState(self.rule)
        self._visited_cells = np.zeros(len(g.cells), dtype=bool)
        self._visited = np.zeros(g.n_zones, dtype=bool)
        self._chosen = np.zeros(g.n_zones, dtype=np.float32)
        self._pose: int | None = None
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._steps = 0
        self._stop = self._out_of_steps = False
        self._walk: _Walk | None = None
        self._probe: _Probe | None = None
        self._hidden = self.policy.initial_hidden(1)
        self._decisions: list[int] = []
        self._decided_at: list[int] = []
        self._poses_seen = 0

    @property
    def target(self) -> str | None:
        return None if self._target is None else self.vocab[self._target]

    @property
    def steps(self) -> int:
        """Actions so far (pose-graph steps between the reported poses)."""
        return self._steps

    @property
    def pose(self) -> RobotPose | None:
        """The last reported pose, snapped to the pose graph (None before the first update)."""
        return None if self._pose is None else self.map.pose_of(self._pose)

    @property
    def decisions(self) -> tuple[int, ...]:
        """The zones chosen so far, in order."""
        return tuple(self._decisions)

    @property
    def decided_at(self) -> tuple[int, ...]:
        """For each decision, how many distinct poses had been reported before its pose (the
        index of the decision's pose in the stream of poses)."""
        return tuple(self._decided_at)

    def _started(self) -> None:
        if self._target is None:
            raise RuntimeError("Navigator: call reset(target) before update() and next_goal()")

    # -- update -------------------------------------------------------------------------------
    def update(
        self, pose: RobotPose | Sequence[float], detections: Sequence[Detection | Sequence] = ()
    ) -> None:
        """The robot's pose and what its detector reported there (category, x, z, confidence;
        map frame). Everything is checked before anything changes: a refused update (a
        ``ValueError`` naming the bad input) leaves the navigator as it was."""
        self._started()
        p = as_pose(pose)
        pid = self.map.pose_id(p)
        if isinstance(detections, (str, bytes)) or not hasattr(detections, "__iter__"):
            raise ValueError(
                f"detections {detections!r}: expected a sequence of Detection or "
                "(category, x, z, confidence)"
            )
        dets = [as_detection(d, i) for i, d in enumerate(detections)]
        cats = [self.resolver.resolve(d.category, f"detection {i}") for i, d in enumerate(dets)]
        detected, positions = self._report(pid, dets, cats)
        self._advance(pid, detected, positions)

    def _report(
        self,
        pid: int,
        dets: list[Detection],
        cats: list[int],
    ) -> tuple[np.ndarray, np.ndarray]:
        """(V,) bool reported categories and (V, 2) positions (internal frame; for several
        reports of a category the one nearest the robot)."""
        v = len(self.vocab)
        detected = np.zeros(v, dtype=bool)
        positions = np.full((v, 2), np.nan)
        here = self.map.pose_of(pid)
        hx, hz = self.map.to_internal(here.x, here.z)
        best = np.full(v, np.inf)
        for d, c in zip(dets, cats, strict=True):
            if d.confidence < self.min_confidence:
                continue
            x, z = self.map.to_internal(d.x, d.z)
            r = float(np.hypot(x - hx, z - hz))
            detected[c] = True
            if r < best[c]:
                best[c] = r
                positions[c] = x, z
        return detected, positions

    def _actions(self, a: int, b: int) -> int:
        if b in self._next[a, : Action.DONE]:
            return 1
        goal = np.zeros(len(self._next), dtype=bool)
        goal[b] = True
        d = int(distance_to_goals(self._next, goal, count_done=False, reverse=self._reverse)[a])
        return max(d, 1)

    def _advance(self, pid: int, detected: np.ndarray, positions: np.ndarray) -> None:
        first = self._pose is None
        if not first and pid == self._pose:
            return  # the same view again: the benchmark observes a pose once per arrival
        if self._stop or self._out_of_steps:
            self._pose = pid
            return
        if not first:
            self._steps += self._actions(self._pose, pid)
        self._pose = pid
        self._poses_seen += 1
        if self._steps >= self.max_steps:  # the benchmark's episode ends here, unobserved
            self._out_of_steps = True
            return
        self._visited_cells[pid // POSES_PER_CELL] = True
        self.online.update(pid, detected, positions if self.rule.forget_after else None)
        self._last = (detected, positions)
        if first:
            return  # checked when the first walk starts, as the controller does
        if self._probe is not None:
            pr = self._probe
            if pid == pr.expected:
                if self._confirm.observe(pid, bool(detected[self._target])):
                    self._stop = True
                    return
                pr.k += 1
                if pr.k < self.rule.probes:
                    pr.expected = int(self._next[pid, probe_action(pid, pr.k, pr.side)])
                    return
                self._probe = None
                self._end_of_step(pid, pr.at_start)
                return
            self._probe = None  # the robot went elsewhere: the look is abandoned
        self._check(pid, detected, positions, at_start=False)
        if self._stop or self._probe is not None or self._walk is None:
            return
        self._end_of_step(pid, at_start=False)

    def _check(self, pid: int, detected: np.ndarray, positions: np.ndarray, at_start: bool) -> None:
        """The controller's rule at a pose: Done on a (confirmed) report, else maybe look again."""
        reported = bool(detected[self._target])
        if self._confirm.observe(pid, reported):
            self._stop = True
            return
        if reported and self._confirm.start_probe(pid):
            x, z = self.map.world.graph.cells[pid // POSES_PER_CELL] * self.map.resolution
            heading = ((pid % POSES_PER_CELL) // len(HORIZONS)) * 360.0 / N_HEADINGS
            side = report_side(float(x), float(z), heading, *positions[self._target])
            self._probe = _Probe(
                side, 0, int(self._next[pid, probe_action(pid, 0, side)]), at_start
            )

    def _end_of_step(self, pid: int, at_start: bool) -> None:
        """A step of the current decision is over (its looks included): arrival, the turn."""
        w = self._walk
        if w is None:
            return
        if w.kind != "turn" and w.spin_left is None:
            while w.then and w.dist[pid] == 0:  # a walk in two legs (near_best): the next leg
                w.dist, w.end = w.then.pop(0)
            if w.dist[pid] == 0:
                if w.spin:
                    w.spin_left = TURN_STEPS
                else:
                    self._complete()
        elif w.spin_left is not None:
            w.spin_left -= 1
            if w.spin_left == 0:
                self._complete()
        elif not at_start:  # the one turn of "nothing left to do here"
            self._complete()

    def _complete(self) -> None:
        self._visited[self._walk.zone] = True
        self._chosen[self._walk.zone] += 1
        self._walk = None

    # -- decisions ----------------------------------------------------------------------------
    def observation(self) -> ZoneObs:
        """What the policy sees at the current pose (as ``ZoneNavEnv.observation``)."""
        self._started()
        if self._pose is None:
            raise RuntimeError("Navigator: call update(pose, detections) before next_goal()")
        g, pid = self.map.graph, self._pose
        dist = self._rules.anchor_dist[:, pid].astype(np.float32)
        valid = self._rules.valid(pid, self._visited_cells)
        feats = self.online.features
        return ZoneObs(
            features=feats,
            present=(feats > 0).any(0) | self.online.seen,
            agent_zone=g.zone_of(pid),
            visited=self._visited.copy(),
            anchor_dist=dist / 100.0,
            prior_target=self.map.prior[:, self._target].astype(np.float32),
            valid=valid,
            target=self._target,
            step_fraction=self._steps / self.max_steps,
            seen_fraction=float(self.online.seen.mean()),
            coverage=self._rules.coverage(self._visited_cells),
            chosen=self._chosen.copy(),
        )

    def next_goal(self) -> Goal:
        """The goal to pursue: the current one until it is reached, then the policy's next
        decision; ``stop`` once the target is found (or the step budget spent)."""
        self._started()
        if self._pose is None:
            raise RuntimeError("Navigator: call update(pose, detections) before next_goal()")
        if not (self._stop or self._out_of_steps or self._probe or self._walk):
            self._decide(self.observation())
        return self._goal()

    @torch.no_grad()
    def _decide(self, obs: ZoneObs) -> None:
        g, pid = self.map.graph, self._pose
        out = self.policy.act(zone_batch(obs, g), self._hidden, deterministic=True)
        self._hidden = out.hidden
        zone = int(out.action[0])
        self._decisions.append(zone)
        self._decided_at.append(self._poses_seen - 1)
        kind, goal = self._rules.plan(zone, pid, self._visited, self._visited_cells)
        if kind == "search":
            dist = distance_to_goals(self._next, goal, count_done=False, reverse=self._reverse)
            self._walk = _Walk(zone, "search", dist, self._walk_end(dist, pid), spin=True)
        elif kind == "turn":
            self._walk = _Walk(
                zone, "turn", None, int(self._next[pid, Action.ROTATE_RIGHT]), spin=False
            )
        else:
            # near: the end moves with the pose; near_best: two legs, each reported in turn
            (dist, _, end), *then = self._rules.table.walk(zone, pid, self._next)
            self._walk = _Walk(
                zone, "anchor", dist, end, self.look_around, then=[(d, e) for d, _, e in then]
            )
        if self._walk.kind != "turn" or self.rule.confirms:  # the controller's check on starting
            self._check(pid, *self._last, at_start=True)
            if self._probe is None and not self._stop:
                self._end_of_step(pid, at_start=True)

    def _walk_end(self, dist: np.ndarray, pid: int) -> int:
        """The pose a greedy walk from ``pid`` reaches first (where the controller arrives)."""
        while dist[pid] > 0:
            pid = int(self._next[pid, greedy_action(self._next, dist, pid)])
        return pid

    def _goal(self) -> Goal:
        zone = self._decisions[-1] if self._decisions else -1
        n = len(self._decisions)
        if self._stop or self._out_of_steps:
            return Goal(zone, self.map.pose_of(self._pose), "stop", True, self._stop, n)
        if self._probe is not None:
            return Goal(zone, self.map.pose_of(self._probe.expected), "probe", False, False, n)
        w = self._walk
        if w.spin_left is not None:
            nxt = int(self._next[self._pose, Action.ROTATE_RIGHT])
            return Goal(zone, self.map.pose_of(nxt), "look_around", False, False, n)
        return Goal(zone, self.map.pose_of(w.end), w.kind, False, False, n)
