"""The configs' schema, generated from the dataclasses (and agent signatures) that validate them.

A setting is declared once: as a field of its dataclass (``RunConfig``, ``A2CConfig``,
``PolicyConfig``, ``ZoneSettings``, ``DetectorConfig``, ``Reperception``, ...) or a keyword of an agent's
``__init__``, with its default and its docstring. :func:`register` stores, in Hydra's
ConfigStore, one node per dataclass under the ``schema`` group, keys and defaults read from the
fields; the YAML files under ``loat_graph/conf`` extend them (``- /schema/algo@_here_: ppo``) and
set only what a preset changes. So a new field is a new setting of ``loat-train``/``loat-eval``,
overridable from the command line (``algo.clip=0.1``), with nothing else to edit.

The nodes are untyped on purpose: the dataclass checks types and ranges itself
(:mod:`loat_graph.validation`), so a bad value is the one-line ``algo.lr: must be > 0, got -1.0``
(exit 2) rather than OmegaConf's multi-line trace. Hydra's struct mode still refuses a key no
dataclass declares (``algo.lrr=1``). ``loat-train --cfg job`` prints every setting.

Code that composes the package's configs itself (``hydra.compose``, or a user's own
``@hydra.main`` with ``pkg://loat_graph.conf`` on ``hydra.searchpath``) calls :func:`register`
first; ``loat-train``, ``loat-eval`` and ``loat-build-graphs`` do.
"""

from __future__ import annotations

import inspect
from dataclasses import MISSING, fields, is_dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

_registered = False


def _plain(value: Any) -> Any:  # noqa: ANN401 - a default of any setting
    """A default as OmegaConf holds it (tuples as lists)."""
    return list(value) if isinstance(value, tuple) else value


def target_of(obj: Any) -> str:  # noqa: ANN401 - a class or function
    return f"{obj.__module__}.{obj.__qualname__}"


def dataclass_node(cls: type, *, target: bool = True, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """``{field: default}`` of the dataclass ``cls`` (``_target_`` first when ``target``);
    fields with a default factory (nested settings, composed from their own group) are left
    out, as are ``skip``."""
    if not is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    node: dict[str, Any] = {"_target_": target_of(cls)} if target else {}
    for f in fields(cls):
        if f.name in skip or f.default is MISSING:
            continue
        node[f.name] = _plain(f.default)
    return node


def signature_node(cls: type, *, skip: tuple[str, ...] = ("settings",)) -> dict[str, Any]:
    """``_target_`` and the keyword defaults of ``cls.__init__`` (an agent), ``skip`` left out
    (``settings``: the zone-graph node, composed from ``conf/zone_graph``)."""
    node: dict[str, Any] = {"_target_": target_of(cls)}
    for name, p in inspect.signature(cls).parameters.items():
        if name in skip or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.default is inspect.Parameter.empty:
            raise TypeError(f"{target_of(cls)}: {name!r} has no default (a config cannot omit it)")
        node[name] = _plain(p.default)
    return node


def nodes() -> dict[tuple[str, str], dict[str, Any]]:
    """Every schema node, keyed by (group, name) under ``schema``."""
    from loat_graph.a3c.config import ALGOS, GROUP_FIELDS, LowLevelConfig, RunConfig
    from loat_graph.baselines.potential import PotentialAgent
    from loat_graph.baselines.zone_agents import (
        LLMGreedyAgent,
        NearestUnvisitedAgent,
        OracleZoneAgent,
        RandomZoneAgent,
    )
    from loat_graph.eval.agents import OracleAgent, RandomAgent
    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.build import PolicyConfig
    from loat_graph.sim.detector import NoiseModel
    from loat_graph.sim.detector_confirm import Reperception
    from loat_graph.sim.visibility import DetectorConfig

    train = dataclass_node(RunConfig, target=False, skip=tuple(GROUP_FIELDS))
    train["lowlevel"] = dataclass_node(LowLevelConfig, target=False)
    out = {("schema", "train"): train}
    for name, cls in ALGOS.items():  # algo_config picks the class by ``name``
        out[("schema/algo", name)] = dataclass_node(cls, target=False)
    out[("schema/model", "policy")] = dataclass_node(PolicyConfig)
    out[("schema/zone_graph", "settings")] = dataclass_node(ZoneSettings)
    out[("schema/detector", "detector")] = dataclass_node(DetectorConfig)
    out[("schema/detector", "noise")] = dataclass_node(NoiseModel)
    out[("schema", "reperception")] = dataclass_node(Reperception, target=False)
    agents = (LLMGreedyAgent, NearestUnvisitedAgent, OracleZoneAgent, RandomZoneAgent)
    for cls in (*agents, PotentialAgent, OracleAgent, RandomAgent):
        out[("schema/agent", cls.__name__)] = signature_node(cls)
    return out


def register() -> None:
    """Store the schema nodes in Hydra's ConfigStore (once per process)."""
    global _registered
    if _registered:
        return
    store = ConfigStore.instance()
    for (group, name), node in nodes().items():
        store.store(group=group, name=name, node=node)
    _registered = True


def compose(config_name: str, overrides: list[str] | tuple[str, ...] = ()) -> DictConfig:
    """The package's config ``config_name`` (``eval``, ``train``, ``build_graphs``) composed
    with ``overrides``, the schema registered first: what scripts and notebooks call instead of
    Hydra's ``initialize_config_module`` + ``compose``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    register()
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        return hydra_compose(config_name, overrides=list(overrides))
