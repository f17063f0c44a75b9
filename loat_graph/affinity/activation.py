r"""Affinity activation (LOAT eq. 5-7): the fused affinities reweight a semantic map channel by
channel or a graph's node embeddings node by node.

:math:`A_F` sums to one over the :math:`|\mathcal{P}|` present objects, so its entries shrink as
maps grow. Both activations therefore use the **scaled** affinities
:math:`\tilde A = |\mathcal{P}|\, A_F` (mean 1 over the present objects): uniform affinities
leave the embeddings unchanged, and a map with twice the objects is not damped twice as much.
A normalisation applied per node or per map position after the activation (LayerNorm over the
feature axis, for one) is invariant to such a positive scalar factor and would cancel it: put
any normalisation before the activation.
"""

from __future__ import annotations

import torch
from torch import Tensor


def scaled_affinity(affinity: Tensor, mask: Tensor) -> Tensor:
    r""":math:`\tilde A_i = |\mathcal{P}|\, A_{F,i}` on present objects, 0 elsewhere.

    Shapes:
        - **affinity**, **mask**: :math:`(*, N)`.
        - **output**: :math:`(*, N)`.
    """
    if affinity.shape[-1] != mask.shape[-1]:
        raise ValueError(
            f"scaled_affinity: affinity has {affinity.shape[-1]} objects, mask {mask.shape[-1]}"
        )
    m = mask.to(affinity.dtype)
    return affinity * m * m.sum(-1, keepdim=True)


def activate_channels(semantic_map: Tensor, affinity: Tensor, mask: Tensor) -> Tensor:
    r"""Channel-wise activation of a semantic map (eq. 5-6, map policies).

    .. math::
        S_m'[h, w, c] = S_m[h, w, c] \cdot |\mathcal{P}|\, A_{F,c},

    with channel :math:`c` the object category :math:`c` and :math:`\mathcal{P}` the categories
    present in the map (``mask``); absent channels become 0.

    Shapes:
        - **semantic_map**: :math:`(*, H, W, C)`.
        - **affinity**, **mask**: :math:`(*, C)`.
        - **output**: :math:`(*, H, W, C)`.
    """
    if semantic_map.dim() < 3 or semantic_map.shape[-1] != affinity.shape[-1]:
        raise ValueError(
            f"activate_channels: semantic map {tuple(semantic_map.shape)} must be "
            f"(*, H, W, C) with C = {affinity.shape[-1]} affinity channels"
        )
    w = scaled_affinity(affinity, mask)  # (*, C)
    return semantic_map * w[..., None, None, :]


def activate_nodes(
    node_emb: Tensor, membership: Tensor, affinity: Tensor, mask: Tensor, empty_value: float = 1.0
) -> Tensor:
    r"""Node-wise activation of graph node embeddings (eq. 7, graph policies such as HOZ).

    .. math::
        E_N'[m] = E_N[m] \cdot \frac{1}{|O_m|} \sum_{i \in O_m} |\mathcal{P}|\, A_{F,i},

    where :math:`O_m` are the present objects of node :math:`m` (``membership`` and ``mask``).
    A node with no present object has no affinity to average: its factor is ``empty_value``
    (default 1, the value uniform affinities give, so an unexplored zone is neither promoted nor
    demoted).

    Args:
        node_emb (Tensor): node embeddings :math:`E_N`.
        membership (Tensor): 1 (or true) where node :math:`m` holds object :math:`i`; fractional
            weights give a weighted mean.
        affinity (Tensor): :math:`A_F`.
        mask (Tensor): bool, objects present in the map.
        empty_value (float): factor of nodes without present objects. (default: ``1.0``)

    Shapes:
        - **node_emb**: :math:`(*, M, F)`.
        - **membership**: :math:`(*, M, N)`.
        - **affinity**, **mask**: :math:`(*, N)`.
        - **output**: :math:`(*, M, F)`.
    """
    if membership.shape[-2] != node_emb.shape[-2] or membership.shape[-1] != affinity.shape[-1]:
        raise ValueError(
            f"activate_nodes: membership {tuple(membership.shape)} must be "
            f"(*, M={node_emb.shape[-2]}, N={affinity.shape[-1]})"
        )
    return node_emb * node_factor(membership, affinity, mask, empty_value)[..., None]


def node_factor(
    membership: Tensor,
    affinity: Tensor,
    mask: Tensor,
    empty_value: float = 1.0,
    count: Tensor | None = None,
) -> Tensor:
    r"""The factor of eq. 7 by which :func:`activate_nodes` scales each node embedding,
    :math:`|O_m|^{-1} \sum_{i \in O_m} |\mathcal{P}|\, A_{F,i}` (``empty_value`` for a node with
    no present object). Since it is one scalar per node, a linear map of the activated embedding
    equals the factor times the linear map of the embedding (the zone policy uses this).

    ``count``: the caller's :math:`|O_m|`, given with a float ``membership`` that is already 0
    wherever ``mask`` is false, which is then used as it is; the same factor, bit for bit, without
    the (*, M, N) masking product and sum (on CPUs the (*, M, N) products are most of the affinity
    variants' extra time). The zone policy (a zone records only present objects) passes each
    zone's mean weights, its membership divided by :math:`|O_m|`, with a count of 1 (0 for a zone
    with no object): the same factor up to float rounding.

    Shapes: membership (*, M, N); affinity, mask (*, N); count (*, M) -> (*, M).
    """
    w = scaled_affinity(affinity, mask)  # (*, N)
    if count is None:
        member = membership.to(w.dtype) * mask.to(w.dtype)[..., None, :]  # (*, M, N)
        count = member.sum(-1)  # (*, M)
    else:
        member = membership
    total = (member * w[..., None, :]).sum(-1)  # (*, M)
    return torch.where(
        count > 0,
        total / count.clamp_min(torch.finfo(w.dtype).tiny),
        torch.full_like(total, empty_value),
    )
