"""Predicting what a zone-level decision will do, without stepping the environment.

:func:`simulate_decision` applies the zone environment's own rules
(:meth:`ZoneRules.decide <loat_graph.policy.zone_env.ZoneRules.decide>`, the grid controller's
walk) to copies of the episode's state, on a :class:`~loat_graph.sim.controller.Rehearsal` that
steps as the episode does but sees the target exactly at a set of goal poses. It says after how
many low-level actions those poses first come into view. The oracle zone agent uses it to look a
few decisions ahead; a test checks it against the real environment, action by action.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from loat_graph.policy.zone_env import ZoneNavEnv
from loat_graph.sim.controller import GridController, Rehearsal


@dataclass(frozen=True)
class ZoneState:
    """What decides a decision's outcome: the pose, the zones and cells visited, the steps taken.

    Attributes:
        pose: current pose id.
        visited: (K,) bool zones chosen before (the environment's ``visited``).
        visited_cells: (N,) bool cells reached in the episode.
        steps: low-level actions taken so far.
    """

    pose: int
    visited: np.ndarray
    visited_cells: np.ndarray
    steps: int

    @staticmethod
    def of(zenv: ZoneNavEnv) -> ZoneState:
        """The current state of a running zone environment (copies, so it can be stepped on)."""
        return ZoneState(
            int(zenv.env.pose_id),
            zenv.visited.copy(),
            zenv.visited_cells.copy(),
            int(zenv.env.steps),
        )


@dataclass(frozen=True)
class Outcome:
    """What a decision would do.

    Attributes:
        poses: the pose after each low-level action, in order (Done not included).
        sees: number of actions after which a goal pose is reached (0: already there), or None.
        state: the state after the decision (when ``sees`` is set: at the pose that sees, before
            the Done; the caller adds the Done's step).
        truncated: the step limit ended the decision before it finished.
    """

    poses: tuple[int, ...]
    sees: int | None
    state: ZoneState
    truncated: bool


def valid_zones(zenv: ZoneNavEnv, state: ZoneState) -> np.ndarray:
    """(K,) bool zones the environment lets the agent choose in ``state`` (its rule,
    :meth:`ZoneRules.valid <loat_graph.policy.zone_env.ZoneRules.valid>`)."""
    return zenv.rules.valid(state.pose, state.visited_cells)


_PLAIN: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _controllers(zenv: ZoneNavEnv) -> tuple[GridController, GridController]:
    """(anchor walks, local searches) walking as ``zenv``'s controllers do, first sight by the
    goal mask: re-perception's confirmations do not apply to a rehearsal."""
    if not zenv.reperception.confirms:
        return zenv.controller, zenv.search
    pair = _PLAIN.get(zenv)
    if pair is None:
        pair = _PLAIN[zenv] = (
            GridController(look_around=zenv.controller.look_around),
            GridController(look_around=zenv.search.look_around),
        )
    return pair


def simulate_decision(zenv: ZoneNavEnv, state: ZoneState, zone: int, goal: np.ndarray) -> Outcome:
    """The outcome of choosing ``zone`` in ``state``, with ``goal`` (P,) bool the poses from which
    the episode would end in success (the target's visibility; exact for the exact detector).

    The rules are the environment's (:meth:`ZoneRules.decide
    <loat_graph.policy.zone_env.ZoneRules.decide>` and ``GridController.go_to``), run on copies
    of ``state`` and a :class:`~loat_graph.sim.controller.Rehearsal` of the episode: every walk
    stops the moment a goal pose is reached, and at the environment's step limit.
    """
    sim = Rehearsal.of(zenv.env, goal, state.pose, state.steps)
    visited, cells = state.visited.copy(), state.visited_cells.copy()
    controller, search = _controllers(zenv)
    zenv.rules.decide(sim, int(zone), visited, cells, controller, search)
    sees = len(sim.poses) if sim.success else None
    steps = sim.steps - 1 if sim.success else sim.steps  # the Done is the caller's to add
    after = ZoneState(sim.pose_id, visited, cells, steps)
    return Outcome(tuple(sim.poses), sees, after, sim.done and not sim.success)
