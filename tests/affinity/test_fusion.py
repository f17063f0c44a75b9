"""Dynamic fusion (eq. 4): gamma at its switches, a hand-set learned gamma, shapes."""

from __future__ import annotations

import math

import pytest
import torch

from loat_graph.affinity.fusion import CONTEXT_DIM, AffinityFusion

A_E = torch.tensor([[0.2, 0.8, 0.0], [0.5, 0.25, 0.25]])
A_G = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5]])


def test_switches_fix_gamma():
    ea = AffinityFusion(state_dim=4, mode="ea")
    ga = AffinityFusion(state_dim=4, mode="ga")
    assert list(ea.parameters()) == [] and list(ga.parameters()) == []
    out_e, out_g = ea(A_E, A_G), ga(A_E, A_G)
    assert torch.equal(out_e.gamma, torch.zeros(2, 1))
    assert torch.equal(out_e.affinity, A_E)
    assert torch.equal(out_g.gamma, torch.ones(2, 1))
    assert torch.equal(out_g.affinity, A_G)


def test_learned_gamma_hand_set():
    f = AffinityFusion(state_dim=2, hidden_dim=3, mode="learned")
    with torch.no_grad():
        for p in f.parameters():
            p.zero_()
        f.out.bias.fill_(math.log(3.0))  # sigmoid(log 3) = 0.75
    state, ctx = torch.randn(2, 2), torch.rand(2, CONTEXT_DIM)
    out = f(A_E, A_G, state, ctx)
    assert torch.allclose(out.gamma, torch.full((2, 1), 0.75))
    assert torch.allclose(out.affinity, 0.75 * A_G + 0.25 * A_E)
    assert torch.allclose(out.affinity.sum(-1), torch.ones(2))


def test_learned_gamma_depends_on_inputs_and_has_gradients():
    torch.manual_seed(0)
    B, H = 5, 16
    f = AffinityFusion(state_dim=H)
    state, ctx = torch.randn(B, H), torch.rand(B, CONTEXT_DIM)
    g = f.gamma(state, ctx)
    assert g.shape == (B, 1) and bool(((g > 0) & (g < 1)).all())
    a_e, a_g = torch.softmax(torch.randn(B, 7), -1), torch.softmax(torch.randn(B, 7), -1)
    out = f(a_e, a_g, state, ctx)
    assert out.affinity.shape == (B, 7)
    out.affinity[:, 0].sum().backward()
    assert f.state_mlp[0].weight.grad is not None and f.context_mlp[0].weight.grad is not None


def test_errors():
    with pytest.raises(ValueError, match="unknown mode 'both'"):
        AffinityFusion(4, mode="both")  # type: ignore[arg-type]
    f = AffinityFusion(4)
    with pytest.raises(ValueError, match="needs the recurrent state"):
        f(A_E, A_G)
    with pytest.raises(ValueError, match=r"expected state \(B, 4\)"):
        f(A_E, A_G, torch.zeros(2, 3), torch.zeros(2, 3))
    with pytest.raises(ValueError, match="same shape"):
        f(A_E, A_G[:, :2], torch.zeros(2, 4), torch.zeros(2, 3))
