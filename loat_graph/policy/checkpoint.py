"""Checkpoints of trained policies: written atomically, read with ``weights_only=True``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

import loat_graph
from loat_graph.io import atomic_write
from loat_graph.policy.model import ZonePolicy

FORMAT = "loat_graph.checkpoint"
VERSION = 1


def architecture(model: ZonePolicy) -> dict[str, Any]:
    return {"affinity": model.affinity_mode, "hidden": model.hidden_dim,
            "key_dim": model.experiential.key_dim if model.experiential is not None else 64,
            "gnn_layers": len(model.gnn)}


def save_checkpoint(path: str | Path, model: ZonePolicy, config: dict[str, Any],
                    counters: dict[str, Any], optimizer: torch.optim.Optimizer | None = None,
                    extra: dict[str, Any] | None = None) -> Path:
    doc = {"format": FORMAT, "version": VERSION, "package_version": loat_graph.__version__,
           "architecture": architecture(model), "model": model.state_dict(),
           "optimizer": optimizer.state_dict() if optimizer is not None else None,
           "counters": dict(counters), "config": config, **(extra or {})}
    return atomic_write(path, lambda tmp: torch.save(doc, tmp))


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} not found")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a truncated or foreign file
        raise ValueError(f"{path}: not a readable loat_graph checkpoint ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path}: not a loat_graph checkpoint (format {FORMAT!r} expected)")
    if doc.get("version") != VERSION:
        raise ValueError(f"{path}: checkpoint format version {doc.get('version')} is not "
                         f"supported by loat_graph {loat_graph.__version__} (needs {VERSION}); "
                         "retrain or use the package version that wrote it")
    return doc


def policy_from_checkpoint(doc: dict[str, Any]) -> ZonePolicy:
    state, arch = doc["model"], doc["architecture"]
    model = ZonePolicy(state["embeddings"], state["relevance"], affinity=arch["affinity"],
                       hidden=arch["hidden"], key_dim=arch["key_dim"], gnn_layers=arch["gnn_layers"])
    model.load_state_dict(state)
    return model


def load_agent(path: str | Path, deterministic: bool = True):  # noqa: ANN201 - PolicyAgent
    """A ``PolicyAgent`` for ``loat-eval checkpoint=PATH``, with the zone-graph settings the
    policy was trained with."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.policy.agent import PolicyAgent
    from loat_graph.policy.graphs import SceneGraphs

    doc = read_checkpoint(path)
    cfg = RunConfig.from_dict(doc["config"])
    graphs = SceneGraphs(cfg.graph, use_prior=cfg.use_prior)
    return PolicyAgent(policy_from_checkpoint(doc), graphs, deterministic=deterministic,
                       look_around=cfg.look_around)
