"""Activation (eq. 5-7): channel-wise and node-wise, with the |P| scaling."""

from __future__ import annotations

import pytest
import torch

from loat_graph.affinity.activation import (
    activate_channels,
    activate_nodes,
    node_factor,
    scaled_affinity,
)

MASK = torch.tensor([True, True, False, True])
A_F = torch.tensor([0.5, 0.25, 0.0, 0.25])  # sums to 1 over the 3 present objects


def test_scaled_affinity():
    assert torch.allclose(scaled_affinity(A_F, MASK), torch.tensor([1.5, 0.75, 0.0, 0.75]))


def test_channels_exact():
    smap = torch.ones(2, 3, 4)  # (H, W, C)
    smap[0, 0] = torch.tensor([2.0, 2.0, 2.0, 2.0])
    out = activate_channels(smap, A_F, MASK)
    assert out.shape == (2, 3, 4)
    assert torch.allclose(out[0, 0], torch.tensor([3.0, 1.5, 0.0, 1.5]))
    assert torch.allclose(out[1, 2], torch.tensor([1.5, 0.75, 0.0, 0.75]))


def test_uniform_affinities_leave_embeddings_unchanged():
    uniform = MASK.float() / 3
    smap = torch.rand(5, 5, 4) * MASK.float()
    assert torch.allclose(activate_channels(smap, uniform, MASK), smap)
    nodes = torch.rand(2, 6)
    member = torch.tensor([[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 0.0]])
    assert torch.allclose(activate_nodes(nodes, member, uniform, MASK), nodes)


def test_nodes_exact_and_empty_node():
    nodes = torch.tensor([[1.0, 2.0], [1.0, 1.0], [4.0, 4.0]])  # (M=3, F=2)
    member = torch.tensor(
        [
            [1.0, 0.0, 0.0, 1.0],  # mean(1.5, 0.75) = 1.125
            [0.0, 1.0, 1.0, 0.0],  # the absent object 2 is ignored: 0.75
            [0.0, 0.0, 1.0, 0.0],
        ]
    )  # no present object: empty_value
    out = activate_nodes(nodes, member, A_F, MASK)
    assert torch.allclose(out, torch.tensor([[1.125, 2.25], [0.75, 0.75], [4.0, 4.0]]))
    out0 = activate_nodes(nodes, member, A_F, MASK, empty_value=0.0)
    assert torch.equal(out0[2], torch.zeros(2))


def test_batched_shapes_match_per_sample():
    torch.manual_seed(0)
    B, M, N, F, H, W = 3, 4, 6, 5, 2, 2
    mask = torch.rand(B, N) > 0.3
    a = torch.softmax(torch.randn(B, N), -1) * mask
    a = a / a.sum(-1, keepdim=True).clamp_min(1e-9)
    nodes, member = torch.randn(B, M, F), (torch.rand(B, M, N) > 0.5).float()
    smap = torch.rand(B, H, W, N)
    out_n, out_c = activate_nodes(nodes, member, a, mask), activate_channels(smap, a, mask)
    assert out_n.shape == (B, M, F) and out_c.shape == (B, H, W, N)
    for b in range(B):
        assert torch.allclose(out_n[b], activate_nodes(nodes[b], member[b], a[b], mask[b]))
        assert torch.allclose(out_c[b], activate_channels(smap[b], a[b], mask[b]))


def test_node_factor_with_the_callers_count_is_the_same_bit_for_bit():
    """The zone policy passes its membership (0 off the mask: a zone records only present
    objects) with its count; the factor is the one node_factor forms itself, exactly."""
    torch.manual_seed(1)
    B, M, N = 5, 7, 9
    mask = torch.rand(B, N) > 0.3
    a = torch.softmax(torch.randn(B, N), -1) * mask
    member = ((torch.rand(B, M, N) > 0.5) & mask[:, None, :]).float()
    member[0, 0] = 0.0  # a node with no object: empty_value
    given = node_factor(member, a, mask, count=member.sum(-1))
    assert torch.equal(given, node_factor(member, a, mask))
    assert given[0, 0].item() == 1.0


def test_layer_norm_after_activation_would_cancel_it():
    """Why docs/affinity.md says: no normalisation after the activation."""
    nodes = torch.randn(3, 8)
    member = torch.eye(3, 4)
    out = activate_nodes(nodes, member, A_F, MASK)
    ln = torch.nn.LayerNorm(8, elementwise_affine=False)
    assert torch.allclose(ln(out), ln(nodes), atol=1e-5)
    assert not torch.allclose(out, nodes)


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"\(\*, H, W, C\)"):
        activate_channels(torch.ones(3, 4), A_F, MASK)
    with pytest.raises(ValueError, match="membership"):
        activate_nodes(torch.ones(3, 2), torch.ones(2, 4), A_F, MASK)
