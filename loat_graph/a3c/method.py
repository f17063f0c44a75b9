"""What a trainable method gives the A3C trainer: its model, its workers and its evaluation agent.

The trainer (backends, logging, validation, checkpoints) is the same for every method; a method
is chosen by its registered short name in ``RunConfig.method`` (``conf/method/*.yaml``), looked
up in the fixed table ``loat_graph.a3c.registry.METHODS``: a checkpoint names its method by that
name, so a checkpoint (data) never chooses what is imported.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from torch import nn

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.registry import METHODS, method_name
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.eval.agents import Agent
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.validation import SettingError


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


def method_class(name: str) -> type:
    """The class of the method registered as ``name`` (``RunConfig.method``: ``zone`` or
    ``lowlevel``; the legacy module paths of released checkpoints are aliases). Any other name
    is refused with the known ones (``ValueError``), and nothing is imported for it."""
    module, cls = METHODS[method_name(name)]
    return getattr(importlib.import_module(module), cls)


def load_method(cfg: RunConfig) -> Method:
    return method_class(cfg.method)(cfg)


def load_agent(path: str | Path, deterministic: bool = True):  # noqa: ANN201 - an Agent
    """The evaluation agent of a checkpoint (``loat-eval checkpoint=PATH``), with the settings
    (zone graphs, ...) the model was trained with. Every error is one ``ValueError`` line that
    names the file (``FileNotFoundError`` for a missing one)."""
    cfg, model = load_model(path)
    return method_class(cfg.method)(cfg).make_agent(model, deterministic=deterministic)


def load_model(path: str | Path) -> tuple[RunConfig, nn.Module]:
    """A checkpoint's run settings and model, with :func:`load_agent`'s errors."""
    doc = read_checkpoint(path)
    try:
        cfg = RunConfig.from_dict(doc["config"])
    except SettingError as exc:  # the key inside the checkpoint's config
        raise ValueError(f"{path}: bad checkpoint config: config.{exc}") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: bad checkpoint config: {exc}") from None
    cls = method_class(cfg.method)
    try:
        model = cls.model_from_checkpoint(doc)
    except (KeyError, RuntimeError) as exc:
        raise ValueError(f"{path}: the weights do not fit method {cfg.method!r} ({exc})") from None
    return cfg, model
