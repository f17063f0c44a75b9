"""Checkpoints for the runtime tests: the released zone policies that load with this code and,
whatever loads, freshly initialised ones written as loat-train writes them."""

from __future__ import annotations

import pytest

from loat_graph.runtime.checkpoints import released_zone_checkpoints, untrained_checkpoint

RELEASED = released_zone_checkpoints()


@pytest.fixture(scope="session")
def untrained(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("checkpoints")
    out = {
        a: untrained_checkpoint(folder / f"untrained-{a}.pt", affinity=a) for a in ("loat", "none")
    }
    # the zones' target prior from the pose model (run setting target_prior=pose_model)
    out["pose"] = untrained_checkpoint(
        folder / "untrained-pose.pt", affinity="none", target_prior="pose_model"
    )
    # and walks that end at the pose model's best pose of each zone (walk_goal=pose_model)
    out["walk"] = untrained_checkpoint(
        folder / "untrained-walk.pt",
        affinity="none",
        target_prior="pose_model",
        walk_goal="pose_model",
    )
    # and walks whose end pose moves with the agent's, tie-broken paths (walk_goal=near)
    out["near"] = untrained_checkpoint(
        folder / "untrained-near.pt", affinity="none", target_prior="pose_model", walk_goal="near"
    )
    # and walks in two legs: near's, then on to the pose model's best pose (walk_goal=near_best)
    out["near_best"] = untrained_checkpoint(
        folder / "untrained-near-best.pt",
        affinity="none",
        target_prior="pose_model",
        walk_goal="near_best",
    )
    return out


def checkpoint_params() -> list:
    """pytest params: the untrained policies, then every released zone checkpoint that loads."""
    untrained = ("loat", "none", "pose", "walk", "near")
    return [pytest.param(f"untrained-{a}", id=f"untrained-{a}") for a in untrained] + [
        pytest.param(str(p), id=p.stem) for p in RELEASED
    ]


@pytest.fixture
def checkpoint(request, untrained):
    name = request.param
    return untrained[name.removeprefix("untrained-")] if name.startswith("untrained-") else name
