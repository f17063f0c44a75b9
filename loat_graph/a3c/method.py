"""What a trainable method gives the A3C trainer: its model, its workers and its evaluation agent.

The trainer (backends, logging, validation, checkpoints) is the same for every method; a method
is chosen by the import path in ``RunConfig.method`` (``conf/method/*.yaml``), as ``_target_``
chooses components elsewhere.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any, Protocol

from torch import nn

from loat_graph.a3c.config import RunConfig
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.eval.agents import Agent


class Worker(Protocol):
    def gradients(self) -> tuple[list, Any]:
        """One rollout: gradients of the trainable parameters (in order) and RolloutStats."""
        ...


class Method(Protocol):
    """A learnable agent family trained by ``loat_graph.a3c.trainer.train``."""

    def __init__(self, cfg: RunConfig) -> None: ...

    def prepare(self, worlds: Sequence, episodes: Sequence[EpisodeSpec]) -> None:
        """Build per-scene data (graphs, ...) in the parent process, before workers fork."""
        ...

    def build_model(self) -> nn.Module: ...

    def architecture(self, model: nn.Module) -> dict[str, Any]:
        """What ``model_from_checkpoint`` needs besides the state dict."""
        ...

    def make_worker(self, rank: int, model: nn.Module, sampler: EpisodeSampler) -> Worker: ...

    def make_agent(self, model: nn.Module, deterministic: bool = True) -> Agent: ...

    @staticmethod
    def model_from_checkpoint(doc: dict[str, Any]) -> nn.Module: ...


def method_class(path: str) -> type:
    """Import ``package.module.Class`` named by ``RunConfig.method``."""
    module, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"method={path!r} cannot be imported ({exc}); expected e.g. "
                         "loat_graph.a3c.zone_method.ZoneMethod") from None


def load_method(cfg: RunConfig) -> Method:
    return method_class(cfg.method)(cfg)
