"""Generalized affinities (LOAT eq. 3): the relevance source's answers, normalised over the
objects present in the map. The relevance S comes from a
:class:`~loat_graph.affinity.relevance.RelevanceSource` (``relevance_matrix`` for a (T, N) table);
the zone policy looks it up per episode and calls :func:`generalized_affinity`."""

from __future__ import annotations

import torch
from torch import Tensor


def generalized_affinity(relevance: Tensor, mask: Tensor) -> Tensor:
    r"""The generalized affinities of LOAT (eq. 3).

    .. math::
        A_{G,i} = \frac{S(o_i, t)}{\sum_{j \in \mathcal{P}} S(o_j, t)}, \quad i \in \mathcal{P},

    and 0 for objects outside :math:`\mathcal{P}`, the objects present in the map (``mask``).

    **No relevant object present** (:math:`\sum_{j \in \mathcal{P}} S(o_j, t) = 0`): the
    source says nothing about this map, so :math:`A_G` is uniform over the present objects,
    :math:`1 / |\mathcal{P}|`; with the activation's scaling by :math:`|\mathcal{P}|`
    (:mod:`loat_graph.affinity.activation`) that leaves the embeddings unchanged. **Empty map**
    (:math:`\mathcal{P} = \emptyset`): :math:`A_G = 0`.

    Args:
        relevance (Tensor): :math:`S(o_i, t)`, values in {0, 1} (non-negative weights also work).
        mask (Tensor): bool, true where the object is present.

    Shapes:
        - **relevance**, **mask**: :math:`(B, N)` or :math:`(N,)`.
        - **output**: the same; rows sum to 1 (0 for an empty map).
    """
    if relevance.shape != mask.shape:
        raise ValueError(
            f"generalized_affinity: relevance {tuple(relevance.shape)} and mask "
            f"{tuple(mask.shape)} must have the same shape"
        )
    if relevance.numel() and bool((relevance < 0).any()):
        raise ValueError("generalized_affinity: relevance must be non-negative (S in {0, 1})")
    m = mask.to(relevance.dtype)
    s = relevance * m
    total = s.sum(-1, keepdim=True)
    count = m.sum(-1, keepdim=True)
    uniform = m / count.clamp_min(1.0)
    return torch.where(total > 0, s / total.clamp_min(torch.finfo(s.dtype).tiny), uniform)
