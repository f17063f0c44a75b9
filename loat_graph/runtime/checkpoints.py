"""Checkpoints for the runtime's checks and benchmarks: the released zone policies that load
with this code, and an untrained zone policy written like a trained one."""

from __future__ import annotations

import logging
from pathlib import Path

import torch

from loat_graph.paths import data_dir

log = logging.getLogger(__name__)


def released_zone_checkpoints() -> list[Path]:
    """The released checkpoints (``loat_graph/data/checkpoints/*.pt``) that load as zone policies
    with this code (a checkpoint of an older layout, or of a low-level method, is left out and
    logged)."""
    from loat_graph.a3c.method import load_agent
    from loat_graph.policy.agent import PolicyAgent

    out = []
    for path in sorted((data_dir() / "checkpoints").glob("*.pt")):
        try:
            agent = load_agent(path)
        except ValueError as exc:
            log.info("%s does not load: %s", path.name, exc)
            continue
        if isinstance(agent, PolicyAgent):
            out.append(path)
        else:
            log.info("%s is not a zone policy (%s)", path.name, type(agent).__name__)
    return out


def untrained_checkpoint(
    path: str | Path,
    affinity: str = "loat",
    seed: int = 0,
    target_prior: str = "room",
    rule_prior: float = 0.0,
    walk_goal: str = "anchor",
) -> Path:
    """Write a freshly initialised ``ZonePolicy`` (``model.affinity=affinity``,
    ``model.rule_prior=rule_prior``, the default zone settings, the run settings
    ``target_prior`` and ``walk_goal``) as a ``loat-train`` checkpoint at ``path``."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.policy.build import PolicyConfig

    cfg = RunConfig(
        name=f"untrained-{affinity}",
        policy=PolicyConfig(affinity=affinity, rule_prior=rule_prior),
        target_prior=target_prior,
        walk_goal=walk_goal,
        seed=seed,
    )
    return untrained_run_checkpoint(path, cfg)


def untrained_run_checkpoint(path: str | Path, cfg) -> Path:  # noqa: ANN001 - RunConfig
    """Write the freshly initialised model of run settings ``cfg`` (its method, policy, zone
    and run settings; weights drawn after ``torch.manual_seed(cfg.seed)``) as a ``loat-train``
    checkpoint at ``path``: the untrained policy of a run's settings and seed."""
    from loat_graph.a3c.method import load_method
    from loat_graph.policy.checkpoint import save_checkpoint

    torch.manual_seed(cfg.seed)
    method = load_method(cfg)
    model = method.build_model()
    return save_checkpoint(
        Path(path),
        model,
        method.architecture(model),
        cfg.to_dict(),
        {"decisions": 0, "episodes": 0},
    )
