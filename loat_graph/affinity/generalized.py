"""Generalized affinities (LOAT eq. 3): the relevance source's answers, normalised over the
objects present in the map."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from loat_graph.affinity.relevance import RelevanceSource, relevance_matrix
from loat_graph.scenes import check_category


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


class GeneralizedAffinity(nn.Module):
    r"""Eq. 3 over a fixed list of object types (the map's channels or the vocabulary), with
    :math:`S` looked up once from a :class:`~loat_graph.affinity.relevance.RelevanceSource`
    into a (T, N) buffer, so a forward pass needs only target indices and the presence mask.

    Args:
        source (RelevanceSource): the relevance source (e.g. table with embedding fallback).
        targets (sequence of str): the target categories; ``target`` indexes this list.
        objects (sequence of str): the object types; the last axis of ``mask`` follows it.

    Shapes:
        - **target**: :math:`(B,)` long, index into ``targets``.
        - **mask**: :math:`(B, N)` bool, true where the object is present.
        - **output**: :math:`(B, N)`, see :func:`generalized_affinity`.
    """

    def __init__(
        self, source: RelevanceSource, targets: Sequence[str], objects: Sequence[str]
    ) -> None:
        super().__init__()
        self.targets = tuple(targets)
        self.objects = tuple(objects)
        s = relevance_matrix(source, self.targets, self.objects)
        self.register_buffer("relevance", torch.as_tensor(s), persistent=False)

    def target_index(self, names: Sequence[str]) -> Tensor:
        """Indices of target names into ``targets``; an unknown name raises with close matches."""
        return torch.tensor(
            [self.targets.index(check_category(n, self.targets)) for n in names], dtype=torch.long
        )

    def forward(self, target: Tensor, mask: Tensor) -> Tensor:
        s = self.relevance[target]  # (B, N)
        return generalized_affinity(s, mask.to(torch.bool))
