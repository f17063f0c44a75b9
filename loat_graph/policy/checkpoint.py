"""Checkpoints of trained policies: written atomically, read with ``weights_only=True``.

A checkpoint names the method that trained it (``RunConfig.method``), which rebuilds the model
and the evaluation agent, so ``loat-eval checkpoint=PATH`` works for every learned method.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

import loat_graph
from loat_graph.io import atomic_write

FORMAT = "loat_graph.checkpoint"
VERSION = 1


def save_checkpoint(path: str | Path, model: torch.nn.Module, architecture: dict[str, Any],
                    config: dict[str, Any], counters: dict[str, Any],
                    optimizer: torch.optim.Optimizer | None = None,
                    extra: dict[str, Any] | None = None) -> Path:
    doc = {"format": FORMAT, "version": VERSION, "package_version": loat_graph.__version__,
           "method": config.get("method"), "architecture": architecture,
           "model": model.state_dict(),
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


def load_agent(path: str | Path, deterministic: bool = True):  # noqa: ANN201 - an Agent
    """The evaluation agent of a checkpoint (``loat-eval checkpoint=PATH``), with the settings
    (zone graphs, ...) the model was trained with."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.method import method_class

    doc = read_checkpoint(path)
    cfg = RunConfig.from_dict(doc["config"])
    cls = method_class(cfg.method)
    try:
        model = cls.model_from_checkpoint(doc)
    except (KeyError, RuntimeError) as exc:
        raise ValueError(f"{path}: the weights do not fit {cfg.method} ({exc})") from None
    return cls(cfg).make_agent(model, deterministic=deterministic)
