"""Checkpoints of trained policies: written atomically, read with ``weights_only=True``.

A checkpoint names the method that trained it by its registered short name
(``RunConfig.method``), which rebuilds the model and the evaluation agent
(``loat_graph.a3c.method.load_agent``), so ``loat-eval checkpoint=PATH`` works for every learned
method.
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path
from typing import Any

import torch

import loat_graph
from loat_graph.io import atomic_write, check_format, read_torch

FORMAT = "loat_graph.checkpoint"
VERSION = 1


def save_checkpoint(
    path: str | Path,
    model: torch.nn.Module,
    architecture: dict[str, Any],
    config: dict[str, Any],
    counters: dict[str, Any],
    optimizer: torch.optim.Optimizer | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "package_version": loat_graph.__version__,
        "method": config.get("method"),
        "architecture": architecture,
        "model": model.state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "counters": dict(counters),
        "config": config,
        **(extra or {}),
    }
    return atomic_write(path, lambda tmp: torch.save(doc, tmp))


#: Paragraphs of torch's load errors that give advice, never right for this package (retrying
#: with ``weights_only=False`` would run whatever code the file names).
_TORCH_ADVICE = re.compile(
    r"weights_only|weights only load failed|file an issue|documentation "
    r"of torch\.load",
    re.IGNORECASE,
)
#: Entries a checkpoint needs besides format and version, with the type each must have.
_REQUIRED = {"config": dict, "architecture": dict, "model": dict}


def _load_failure(path: Path, exc: BaseException) -> str:
    """Why torch could not read ``path``: the exception's class and its first plain statement,
    without torch's advice (``weights_only=False``) and on one line."""
    if path.is_file() and path.stat().st_size == 0:
        return "empty file"
    kept = [p.strip() for p in str(exc).splitlines() if p.strip() and not _TORCH_ADVICE.search(p)]
    reason = " ".join(kept[0].split())[:200] if kept else ""
    if not reason and isinstance(exc, pickle.UnpicklingError):
        reason = "not a plain tensor file"
    return f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__


def _first_non_finite(state: dict[str, Any]) -> str | None:
    """The first key of a state dict whose floating (or complex) tensor holds NaN or inf."""
    for key, value in state.items():
        if (
            isinstance(value, torch.Tensor)
            and (value.is_floating_point() or value.is_complex())
            and not bool(torch.isfinite(value).all())
        ):
            return str(key)
    return None


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The document of a checkpoint written by :func:`save_checkpoint`, read with
    ``weights_only=True`` (a file naming code is refused, never run).

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` (one line naming the file)
    for an empty, truncated or foreign file, another format version, a missing ``config``,
    ``architecture`` or ``model`` entry, and NaN or inf in any floating tensor of ``model``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} not found")
    doc = read_torch(
        path,
        lambda exc: f"{path}: not a readable loat_graph checkpoint ({_load_failure(path, exc)})",
    )
    doc = check_format(
        doc,
        FORMAT,
        VERSION,
        foreign=f"{path}: not a loat_graph checkpoint (format {FORMAT!r} expected)",
        other_version=lambda v: (
            f"{path}: checkpoint format version {v} is not supported by loat_graph "
            f"{loat_graph.__version__} (needs {VERSION}); retrain or use the package version "
            "that wrote it"
        ),
    )
    for key, kind in _REQUIRED.items():
        if key not in doc:
            raise ValueError(
                f"{path}: checkpoint has no {key!r} entry; it was not written by "
                "loat-train (save_checkpoint writes config, architecture and model)"
            )
        if not isinstance(doc[key], kind):
            raise ValueError(
                f"{path}: checkpoint entry {key!r} is a {type(doc[key]).__name__}, "
                f"not a {kind.__name__}"
            )
    bad = _first_non_finite(doc["model"])
    if bad is not None:
        raise ValueError(
            f"{path}: weight {bad!r} holds NaN or inf; the checkpoint is unusable "
            "(a diverged run?); use an earlier checkpoint or retrain"
        )
    return doc
