"""Comparison of the project's room-type priors with HOZ's own zone graphs (``scence_graph/*.mat``).

Zones of the two graphs are matched first (Hungarian, HOZ's weights over HOZ's 22 classes); then
node features and edge weights are correlated (Pearson) over matched zones.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from loat_graph.graph.prior import RoomPrior, assign
from loat_graph.io import read_json

#: HOZ's file names per room type.
HOZ_FILES = {
    "kitchen": "Kitchens",
    "living_room": "Living_Rooms",
    "bedroom": "Bedrooms",
    "bathroom": "Bathrooms",
}


@dataclass(frozen=True)
class HozGraph:
    """One of HOZ's room-type graphs. Shapes: features (K, C) over ``classes``, edges (K, K)."""

    room_type: str
    classes: tuple[str, ...]
    features: np.ndarray
    edges: np.ndarray


def load_hoz_graphs(folder: str | Path) -> dict[str, HozGraph]:
    """Read ``zone_graphs/{Kitchens,...}.json`` (the converted HOZ ``.mat`` files)."""
    out = {}
    for room, name in HOZ_FILES.items():
        doc = read_json(Path(folder) / f"{name}.json")
        out[room] = HozGraph(
            room,
            tuple(doc["classes"]),
            np.asarray(doc["node_features"], float),
            np.asarray(doc["edges"], float),
        )
    return out


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.ravel(a).astype(float), np.ravel(b).astype(float)
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def compare_prior(
    prior: RoomPrior, hoz: HozGraph, n_perm: int = 1000, seed: int = 0
) -> dict[str, Any]:
    """Correlations between a prior (restricted to HOZ's classes) and HOZ's graph.

    Returns: ``node_corr`` (features of matched zones, K x C values), ``edge_corr`` (off-diagonal
    proximity of matched zone pairs, K(K-1)/2 values), ``class_corr`` (mean frequency of each
    class over zones: needs no matching), ``node_corr_random`` (mean node correlation over
    ``n_perm`` random matchings: what the matching adds), and the mean off-diagonal edge weights.
    """
    cols = [prior.vocab.index(c) for c in hoz.classes]
    ours = prior.features[:, cols].astype(float)  # (K, C)
    if ours.shape != hoz.features.shape:
        raise ValueError(
            f"compare_prior({prior.room_type}): our prior has {ours.shape[0]} zones, "
            f"HOZ's {hoz.features.shape[0]}; build with zones={hoz.features.shape[0]}"
        )
    match = assign(ours, hoz.features)  # our zone i <-> HOZ zone match[i]
    theirs = hoz.features[match]
    iu = np.triu_indices(len(match), 1)
    rng = np.random.default_rng(seed)
    rand = [_pearson(ours, hoz.features[rng.permutation(len(match))]) for _ in range(n_perm)]
    return {
        "room_type": prior.room_type,
        "scenes": len(prior.scenes),
        "match": match.tolist(),
        "node_corr": _pearson(ours, theirs),
        "node_corr_random": float(np.nanmean(rand)),
        "class_corr": _pearson(ours.mean(0), hoz.features.mean(0)),
        "edge_corr": _pearson(prior.proximity[iu], hoz.edges[np.ix_(match, match)][iu]),
        "mean_feature_ours": float(ours.mean()),
        "mean_feature_hoz": float(hoz.features.mean()),
        "mean_edge_ours": float(prior.proximity[iu].mean()),
        "mean_edge_hoz": float(hoz.edges[iu].mean()),
        "edge_std_ours": float(prior.proximity[iu].std()),
        "edge_std_hoz": float(hoz.edges[iu].std()),
    }
