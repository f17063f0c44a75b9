"""The distributions that E.A., G.A. and LOAT put over a map's objects, read out of a trained
policy's modules (or, for G.A., straight from the relevance table), and what "near the target"
means for scoring them (LOAT's Fig. 4, made quantitative by ``scripts/unseen_affinities.py``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from loat_graph.affinity import generalized_affinity
from loat_graph.graph import ZoneGraph
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import ZonePolicy
from loat_graph.policy.zone_env import ZoneObs
from loat_graph.scenes import ObjectInstance, Scene


def map_objects(graph: ZoneGraph) -> np.ndarray:
    """(V,) bool the categories the map shows before an episode: recorded by the mapping run
    (its map prior) and seen from at least one pose."""
    return np.asarray(graph.features > 0).any(0) & np.asarray(graph.recorded)


def start_observation(graph: ZoneGraph, target: int, present: np.ndarray | None = None) -> ZoneObs:
    """The zone observation at an episode's start with nothing detected yet (agent in zone 0,
    nothing visited, zero step fraction): the context the affinities are read in."""
    k = graph.n_zones
    present = map_objects(graph) if present is None else np.asarray(present, dtype=bool)
    return ZoneObs(
        features=np.array(graph.features, np.float32),
        present=present,
        agent_zone=0,
        visited=np.zeros(k, bool),
        anchor_dist=np.zeros(k, np.float32),
        prior_target=np.zeros(k, np.float32),
        valid=np.ones(k, bool),
        target=target,
        step_fraction=0.0,
        seen_fraction=0.0,
        coverage=np.zeros(k, np.float32),
        chosen=np.zeros(k, np.float32),
    )


@torch.no_grad()
def policy_affinities(
    policy: ZonePolicy, obs: ZoneObs, graph: ZoneGraph, hidden: torch.Tensor | None = None
) -> dict[str, np.ndarray | float]:
    r"""A policy's affinities over the vocabulary at one decision.

    Returns ``ea`` (eq. 1-2, zeros when the policy has no E.A. module), ``ga`` (eq. 3 with the
    policy's relevance buffer), ``fused`` :math:`A_F = \gamma A_G + (1 - \gamma) A_E` (eq. 4, what
    the policy uses; ``model.affinities``) and ``gamma``. ``hidden``: the LSTM state (B=1, H),
    zeros by default (the episode's start).

    Shapes: each array (V,), zero outside ``obs.present``.
    """
    if policy.affinity_mode == "none":
        raise ValueError(
            "policy_affinities: the policy has no affinity module (affinity='none', "
            "HOZ); use an ea, ga or loat checkpoint"
        )
    batch = zone_batch(obs, graph)
    h = policy.initial_hidden(1)[0] if hidden is None else hidden
    fused, gamma = policy.affinities(batch, h)
    a_e, a_g = module_affinities(policy, obs.target, obs.present)
    return {"ea": a_e, "ga": a_g, "fused": fused[0].numpy(), "gamma": float(gamma[0, 0])}


@torch.no_grad()
def module_affinities(
    policy: ZonePolicy, target: int, present: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """E.A. (eq. 1-2; zeros without the module) and G.A. (eq. 3, the policy's relevance buffer)
    of one target over the present objects; neither depends on the LSTM state.

    Shapes: present (V,) bool -> two (V,) arrays."""
    mask = torch.as_tensor(np.asarray(present, dtype=bool))[None]  # (1, V)
    t = torch.tensor([int(target)])
    a_g = generalized_affinity(policy.relevance[t], mask)
    if policy.experiential is None:
        return np.zeros(mask.shape[1], np.float32), a_g[0].numpy()
    a_e = policy.experiential(policy.embeddings[t], policy.embeddings, mask)
    return a_e[0].numpy(), a_g[0].numpy()


def table_affinity(relevance: np.ndarray, present: np.ndarray) -> np.ndarray:
    """G.A. without a policy (gamma = 1): eq. 3 of the relevance row over the present objects.

    Shapes: relevance (V,), present (V,) bool -> (V,)."""
    return generalized_affinity(
        torch.as_tensor(relevance, dtype=torch.float32), torch.as_tensor(present, dtype=torch.bool)
    ).numpy()


def footprint_distance(a: ObjectInstance, b: ObjectInstance) -> float:
    """Horizontal distance between two objects' axis-aligned bounding boxes (0 when their
    footprints overlap), metres."""
    gap = [
        max(0.0, abs(a.aabb_center[i] - b.aabb_center[i]) - (a.aabb_size[i] + b.aabb_size[i]) / 2)
        for i in (0, 2)
    ]
    return float(np.hypot(*gap))


def near_target(scene: Scene, target: str, vocab: Sequence[str], radius: float = 1.5) -> np.ndarray:
    """(V,) bool object types (not the target) with an instance within ``radius`` metres
    (:func:`footprint_distance`) of some instance of ``target`` in ``scene``."""
    index = {c: i for i, c in enumerate(vocab)}
    targets = [o for o in scene.objects if o.type == target]
    out = np.zeros(len(vocab), dtype=bool)
    for o in scene.objects:
        if o.type != target and any(footprint_distance(o, t) <= radius for t in targets):
            out[index[o.type]] = True
    return out
