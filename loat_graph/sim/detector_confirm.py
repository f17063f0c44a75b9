"""Re-perception (SG-Nav's idea): a target report must be confirmed from several views before Done,
and the grid controller looks again from the neighbouring views of the cell when it is not.

The rule lives in :class:`ConfirmState` (which views count, when to look again) and
:func:`probe_action` (where to look);
:class:`ConfirmingController` is the grid controller walking with it, and the runtime
``Navigator`` applies the same state to the poses a robot reports. The step cost is counted: every
extra look is a low-level action of the episode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from loat_graph.sim.controller import GridController, Walk, WalkResult
from loat_graph.sim.detector import pose_view
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.grid import HORIZONS, Action


@dataclass(frozen=True)
class Reperception:
    """Settings of re-perception (the defaults are off: today's first-sight Done).

    Args:
        confirm_views: Done only once this many distinct poses among the last ``1 + probes``
            views reported the target, the current one included (:class:`ConfirmState`;
            default 1: Done at the first report).
        probes: when a report is not confirmed yet, look from up to this many neighbouring views
            of the cell (:data:`PROBE_ACTIONS`: a turn towards the report, the other horizon, the
            turn back), each a low-level action; once per pose (default 3).
        forget_after: an object reported during the episode is forgotten by the online zone graph
            after this many consecutive views of its place that do not report it (default 0:
            never; :class:`~loat_graph.graph.online.OnlineZoneGraph`).
    """

    confirm_views: int = 1
    probes: int = 3
    forget_after: int = 0

    def __post_init__(self) -> None:
        if int(self.confirm_views) != self.confirm_views or self.confirm_views < 1:
            raise ValueError(
                f"Reperception.confirm_views={self.confirm_views!r} must be an integer >= 1"
            )
        if int(self.probes) != self.probes or not 0 <= self.probes <= len(PROBE_ACTIONS):
            raise ValueError(
                f"Reperception.probes={self.probes!r} must be an integer in "
                f"[0, {len(PROBE_ACTIONS)}]"
            )
        if int(self.forget_after) != self.forget_after or self.forget_after < 0:
            raise ValueError(
                f"Reperception.forget_after={self.forget_after!r} must be an integer >= 0"
            )

    @property
    def confirms(self) -> bool:
        return self.confirm_views > 1


#: The looks from the neighbouring views: a turn towards the report, the other horizon, the
#: turn back ("toggle" is LookDown at horizon 0, LookUp at 30; "towards" and "back" turn by
#: 45 degrees to the side of the report and back).
PROBE_ACTIONS = ("towards", "toggle", "back")


def probe_action(pose_id: int, step: int, side: int) -> int:
    """The low-level action of probe ``step`` (0-based), taken from ``pose_id`` (the pose the
    previous probe reached); ``side`` is +1 when the report lies right of the heading at the
    probe's start (:func:`report_side`), -1 left."""
    a = PROBE_ACTIONS[step]
    if a == "toggle":
        return int(Action.LOOK_DOWN if int(pose_id) % len(HORIZONS) == 0 else Action.LOOK_UP)
    right = (a == "towards") == (side > 0)
    return int(Action.ROTATE_RIGHT if right else Action.ROTATE_LEFT)


def report_side(x: float, z: float, heading_deg: float, px: float, pz: float) -> int:
    """+1 when the point (px, pz) lies right of (or straight along, or at) the heading from
    (x, z), -1 when left (heading 0 faces +z, 90 faces +x). A report without a position
    (NaN) counts as right."""
    if not (np.isfinite(px) and np.isfinite(pz)):
        return 1
    bearing = np.degrees(np.arctan2(px - x, pz - z))
    return -1 if (bearing - heading_deg + 180.0) % 360.0 - 180.0 < 0 else 1


class ConfirmState:
    """The re-perception rule over one episode: the last views and whether each reported the
    target, and the poses already probed.

    A report is confirmed when at least ``confirm_views`` distinct poses among the last
    ``1 + probes`` views reported the target (the current view included). Under the noise model
    a false report is independent from view to view, so it rarely repeats within a few looks,
    while a real target seen again from the neighbouring views does. Looking again from the pose
    just looked from is not a new view, and a pose counts once (its report would repeat).

    Args:
        rule: the settings.
    """

    def __init__(self, rule: Reperception) -> None:
        self.rule = rule
        self.window = max(1 + rule.probes, rule.confirm_views)
        self.reset()

    def reset(self) -> None:
        self.recent: list[tuple[int, bool]] = []  # (pose id, reported), oldest first
        self.probed: set[int] = set()

    def observe(self, pose_id: int, reported: bool) -> bool:
        """One view: ``reported`` whether it reported the target. Returns True when the target
        is confirmed at this pose (Done may be issued)."""
        pose_id, reported = int(pose_id), bool(reported)
        if not self.recent or self.recent[-1][0] != pose_id:
            self.recent = [*self.recent, (pose_id, reported)][-self.window :]
        poses = {p for p, r in self.recent if r}
        return reported and len(poses) >= self.rule.confirm_views

    def start_probe(self, pose_id: int) -> bool:
        """True (once per pose) when an unconfirmed report at ``pose_id`` calls for a look from
        the neighbouring views."""
        if self.rule.probes == 0 or int(pose_id) in self.probed:
            return False
        self.probed.add(int(pose_id))
        return True


class ConfirmingController(GridController):
    """The grid controller with re-perception: Done only on a confirmed report; an unconfirmed
    one makes it look from the neighbouring views (:data:`PROBE_ACTIONS`) before walking on.

    ``state`` (a :class:`ConfirmState`) is the episode's; the zone environment resets it. With
    ``confirm_views=1`` it walks exactly as :class:`GridController` (tested).
    """

    def __init__(self, state: ConfirmState, look_around: bool = False) -> None:
        super().__init__(look_around=look_around, stop_on_target=True)
        self.state = state

    def make_walk(
        self, env: GridNavEnv, on_pose: Callable[[int, np.ndarray], object] | None = None
    ) -> _ConfirmingWalk:
        """``GridController.go_to``'s walk, with Done only once a sighting is confirmed."""
        return _ConfirmingWalk(env, self.state, on_pose)

    def turn(
        self, env: GridNavEnv, on_pose: Callable[[int, np.ndarray], object] | None = None
    ) -> WalkResult:
        """One RotateRight with the same checks (the zone environment's "nothing left to do
        here" step)."""
        walk = _ConfirmingWalk(env, self.state, on_pose)
        if not walk.finished:
            walk.step(Action.ROTATE_RIGHT)
        return walk.result(True)


class _ConfirmingWalk(Walk):
    """One walk: the controller's bookkeeping, with the re-perception rule at every pose."""

    def __init__(
        self,
        env: GridNavEnv,
        state: ConfirmState,
        on_pose: Callable[[int, np.ndarray], object] | None,
    ) -> None:
        self.state = state  # before Walk.__init__, which checks the start pose
        super().__init__(env, True, on_pose)

    def check(self, detected: np.ndarray) -> None:
        env = self.env
        if self.finished:
            return
        reported = bool(detected[env.target_idx])
        if self.state.observe(env.pose_id, reported):
            self.apply(Action.DONE)
            return
        if not reported or not self.state.start_probe(env.pose_id):
            return
        x, z, heading, _ = pose_view(env.world, env.pose_id)
        px, pz = env.detector.positions(env.pose_id, detected)[env.target_idx]
        side = report_side(x, z, heading, px, pz)
        for k in range(self.state.rule.probes):
            self.apply(probe_action(env.pose_id, k, side))
            if self.finished:
                return
            if self.state.observe(env.pose_id, bool(self.look()[env.target_idx])):
                self.apply(Action.DONE)
                return
