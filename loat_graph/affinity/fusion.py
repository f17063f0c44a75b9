"""Dynamic fusion (LOAT eq. 4): a learned, state-dependent mix of the generalized and the
experiential affinities, with switches for the E.A.-only and G.A.-only ablations."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor, nn

#: Context features, in this order: the step fraction (steps taken / step limit), the share of
#: the scene's zones visited so far, and the fraction of the object vocabulary seen so far (the
#: zone policy computes them per decision, ``loat_graph.policy.inputs``).
CONTEXT_DIM = 3
CONTEXT_FEATURES = ("step_fraction", "zones_visited_share", "vocabulary_seen_fraction")
FusionMode = Literal["learned", "ea", "ga"]


@dataclass(frozen=True)
class FusedAffinity:
    """The fused affinities and the mixing weight that produced them."""

    affinity: Tensor  # (B, N)
    gamma: Tensor  # (B, 1)


def _mlp(inp: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())


class AffinityFusion(nn.Module):
    r"""The dynamic fusion of LOAT (eq. 4).

    .. math::
        \gamma = \sigma\big(W_f\,[\mathrm{MLP}_h(h) \,\|\, \mathrm{MLP}_c(c)] + b_f\big),
        \qquad A_F = \gamma\, A_G + (1 - \gamma)\, A_E,

    where :math:`h` is the policy's recurrent (LSTM) state, :math:`c` the :data:`CONTEXT_DIM`
    context features (:data:`CONTEXT_FEATURES`, built by ``loat_graph.policy.inputs``), and each MLP is
    ``Linear -> ReLU -> Linear -> ReLU``. ``mode="ea"`` fixes :math:`\gamma = 0` (E.A. only) and
    ``mode="ga"`` fixes :math:`\gamma = 1` (G.A. only); they have no parameters and ignore the
    state and context. As :math:`A_G` and :math:`A_E` both sum to 1 over the present objects,
    so does :math:`A_F`.

    Args:
        state_dim (int): size :math:`H` of the recurrent state.
        hidden_dim (int): width of both MLPs. (default: ``64``)
        context_dim (int): size of the context features. (default: :data:`CONTEXT_DIM`)
        mode (str): ``"learned"``, ``"ea"`` or ``"ga"``. (default: ``"learned"``)

    Shapes:
        - **a_e**, **a_g**: :math:`(B, N)`.
        - **state**: :math:`(B, H)`; **context**: :math:`(B, C)` (may be ``None`` in fixed modes).
        - **output**: :class:`FusedAffinity` with ``affinity`` :math:`(B, N)` and ``gamma``
          :math:`(B, 1)`.
    """

    def __init__(
        self,
        state_dim: int,
        hidden_dim: int = 64,
        context_dim: int = CONTEXT_DIM,
        mode: FusionMode = "learned",
    ) -> None:
        super().__init__()
        if mode not in ("learned", "ea", "ga"):
            raise ValueError(
                f"AffinityFusion: unknown mode {mode!r}; use 'learned', 'ea' "
                "(gamma = 0, E.A. only) or 'ga' (gamma = 1, G.A. only)"
            )
        self.mode = mode
        self.state_dim, self.hidden_dim, self.context_dim = state_dim, hidden_dim, context_dim
        if mode == "learned":
            self.state_mlp = _mlp(state_dim, hidden_dim)
            self.context_mlp = _mlp(context_dim, hidden_dim)
            self.out = nn.Linear(2 * hidden_dim, 1)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Linear):
                m.reset_parameters()

    def gamma(
        self,
        state: Tensor | None,
        context: Tensor | None,
        batch: int | None = None,
        like: Tensor | None = None,
    ) -> Tensor:
        """The mixing weight :math:`\\gamma`, shape (B, 1)."""
        if self.mode != "learned":
            ref = like if like is not None else state if state is not None else context
            if ref is None and batch is None:
                raise ValueError("AffinityFusion.gamma: pass state, context or batch")
            b = batch if batch is not None else ref.shape[0]
            kw = {} if ref is None else {"dtype": ref.dtype, "device": ref.device}
            return torch.full((b, 1), 1.0 if self.mode == "ga" else 0.0, **kw)
        if state is None or context is None:
            raise ValueError(
                "AffinityFusion: mode 'learned' needs the recurrent state and the context features"
            )
        if state.shape[-1] != self.state_dim or context.shape[-1] != self.context_dim:
            raise ValueError(
                f"AffinityFusion: expected state (B, {self.state_dim}) and context "
                f"(B, {self.context_dim}), got {tuple(state.shape)} and "
                f"{tuple(context.shape)}"
            )
        z = torch.cat([self.state_mlp(state), self.context_mlp(context)], dim=-1)  # (B, 2*hid)
        return torch.sigmoid(self.out(z))  # (B, 1)

    def forward(
        self, a_e: Tensor, a_g: Tensor, state: Tensor | None = None, context: Tensor | None = None
    ) -> FusedAffinity:
        if a_e.shape != a_g.shape:
            raise ValueError(
                f"AffinityFusion: A_E {tuple(a_e.shape)} and A_G "
                f"{tuple(a_g.shape)} must have the same shape"
            )
        g = self.gamma(state, context, batch=a_e.shape[0], like=a_e)  # (B, 1)
        return FusedAffinity(affinity=g * a_g + (1.0 - g) * a_e, gamma=g)

    def extra_repr(self) -> str:
        return (
            f"state_dim={self.state_dim}, hidden_dim={self.hidden_dim}, "
            f"context_dim={self.context_dim}, mode={self.mode!r}"
        )
