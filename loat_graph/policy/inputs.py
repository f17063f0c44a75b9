"""Turning zone-level observations into the policy's tensors."""

from __future__ import annotations

import numpy as np
import torch

from loat_graph.graph import ZoneGraph
from loat_graph.policy.model import ZoneBatch
from loat_graph.policy.zone_env import ZoneObs


def zone_batch(obs: ZoneObs, graph: ZoneGraph) -> ZoneBatch:
    """A batch of one decision (B = 1). Context: [step fraction, share of zones visited,
    share of the vocabulary seen] (``loat_graph.affinity.CONTEXT_FEATURES``)."""
    k = graph.n_zones
    in_zone = np.zeros(k, np.float32)
    in_zone[obs.agent_zone] = 1.0
    scalars = np.stack(
        [
            in_zone,
            obs.visited.astype(np.float32),
            obs.anchor_dist,
            obs.prior_target,
            obs.features[:, obs.target],
            obs.coverage,  # the N_MEMORY scalars, read by a zone_memory policy only
            obs.chosen / 5.0,
        ],
        -1,
    )  # (K, N_SCALARS + N_MEMORY)
    context = np.array([obs.step_fraction, obs.visited.mean(), obs.seen_fraction], np.float32)
    return ZoneBatch(
        features=torch.from_numpy(np.ascontiguousarray(obs.features, np.float32))[None],
        present=torch.from_numpy(obs.present)[None],
        scalars=torch.from_numpy(scalars.astype(np.float32))[None],
        adjacency=torch.from_numpy(np.asarray(graph.proximity, np.float32))[None],
        valid=torch.from_numpy(obs.valid)[None],
        target=torch.tensor([obs.target]),
        context=torch.from_numpy(context)[None],
    )
