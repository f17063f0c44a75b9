"""Experiential affinities (LOAT eq. 1-2): learned attention of the target over the objects that
are present in the map."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def masked_softmax(scores: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    r"""Softmax over the entries where ``mask`` is true; masked entries are exactly 0.

    A slice with no true entry (an empty map) gives all zeros, never NaN, and passes zero
    gradients.

    Shapes:
        - **scores**, **mask**: any shape, the same (or broadcastable); ``mask`` is bool.
        - **output**: the shape of ``scores``.
    """
    mask = mask.to(torch.bool)
    filled = scores.masked_fill(~mask, torch.finfo(scores.dtype).min)
    return torch.softmax(filled, dim=dim) * mask.to(scores.dtype)


class ExperientialAffinity(nn.Module):
    r"""The experiential affinities of LOAT (eq. 1-2): how much the target attends to each
    object present in the map, learned from navigation experience.

    .. math::
        Q = W_q\, e(t), \qquad K_i = W_k\, e(o_i), \qquad
        A_{E,i} = \frac{\exp(Q K_i^\top / \sqrt{d_k})}
                       {\sum_{j \in \mathcal{P}} \exp(Q K_j^\top / \sqrt{d_k})},
        \quad i \in \mathcal{P},

    and :math:`A_{E,i} = 0` for objects :math:`i \notin \mathcal{P}`, the set of objects present
    in the map (``mask``). :math:`e(\cdot)` are text embeddings of the category names
    (:mod:`loat_graph.affinity.text`). A map with no object gives :math:`A_E = 0`.

    Args:
        embed_dim (int): size :math:`D` of the text embeddings.
        key_dim (int): size :math:`d_k` of queries and keys. (default: ``64``)
        bias (bool): whether :math:`W_q, W_k` have a bias. (default: ``False``)

    Shapes:
        - **target**: :math:`(B, D)` embedding of each episode's target.
        - **objects**: :math:`(B, N, D)`, or :math:`(N, D)` shared by the batch (e.g. the whole
          vocabulary).
        - **mask**: :math:`(B, N)` bool, true where the object is present, or :math:`(N,)`.
        - **output**: :math:`(B, N)`, each row sums to 1 over present objects (0 if none).
    """

    def __init__(self, embed_dim: int, key_dim: int = 64, bias: bool = False) -> None:
        super().__init__()
        if embed_dim <= 0 or key_dim <= 0:
            raise ValueError(
                f"ExperientialAffinity: embed_dim ({embed_dim}) and key_dim "
                f"({key_dim}) must be positive"
            )
        self.embed_dim = embed_dim
        self.key_dim = key_dim
        self.query = nn.Linear(embed_dim, key_dim, bias=bias)
        self.key = nn.Linear(embed_dim, key_dim, bias=bias)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        self.query.reset_parameters()
        self.key.reset_parameters()

    def scores(self, target: Tensor, objects: Tensor) -> Tensor:
        r""":math:`Q K_i^\top / \sqrt{d_k}` before masking, shape :math:`(B, N)`."""
        if target.dim() != 2 or target.shape[-1] != self.embed_dim:
            raise ValueError(
                f"ExperientialAffinity: target must be (B, {self.embed_dim}), got "
                f"{tuple(target.shape)}"
            )
        if objects.dim() not in (2, 3) or objects.shape[-1] != self.embed_dim:
            raise ValueError(
                f"ExperientialAffinity: objects must be (B, N, {self.embed_dim}) or "
                f"(N, {self.embed_dim}), got {tuple(objects.shape)}"
            )
        q = self.query(target)  # (B, d_k)
        k = self.key(objects)  # (B, N, d_k) or (N, d_k)
        if k.dim() == 2:
            s = q @ k.T  # (B, N)
        else:
            if k.shape[0] != q.shape[0]:
                raise ValueError(
                    f"ExperientialAffinity: batch of objects ({k.shape[0]}) differs "
                    f"from batch of targets ({q.shape[0]})"
                )
            s = torch.einsum("bd,bnd->bn", q, k)
        return s / math.sqrt(self.key_dim)

    def forward(self, target: Tensor, objects: Tensor, mask: Tensor) -> Tensor:
        s = self.scores(target, objects)  # (B, N)
        if mask.shape[-1] != s.shape[-1]:
            raise ValueError(
                f"ExperientialAffinity: mask has {mask.shape[-1]} objects, "
                f"objects have {s.shape[-1]}"
            )
        return masked_softmax(s, mask.expand_as(s), dim=-1)

    def of_vocabulary(
        self, vocab: Tensor, target: Tensor, mask: Tensor, table: bool = False
    ) -> Tensor:
        r"""The affinities of targets given as indices into a vocabulary that is also the set of
        objects: ``self(vocab[target], vocab, mask)``. ``table``: the :math:`V \times V` scores
        of the vocabulary are formed once and their rows gathered, instead of a query for each
        of the B targets: the same values up to float rounding, and less work where B is
        several times V (a training update's T x N decisions).

        Shapes: vocab (V, D); target (B,) long; mask (B, V) bool -> (B, V).
        """
        if not table:
            return self(vocab[target], vocab, mask)
        s = self.scores(vocab, vocab)[target]  # (B, V)
        if mask.shape != s.shape:
            raise ValueError(
                f"ExperientialAffinity: mask {tuple(mask.shape)} must be {tuple(s.shape)}"
            )
        return masked_softmax(s, mask, dim=-1)

    def extra_repr(self) -> str:
        return f"embed_dim={self.embed_dim}, key_dim={self.key_dim}"
