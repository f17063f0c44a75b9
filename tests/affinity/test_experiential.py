"""Experiential affinities (eq. 1-2) on hand-made embeddings with identity projections."""

from __future__ import annotations

import math

import pytest
import torch

from loat_graph.affinity.experiential import ExperientialAffinity, masked_softmax


def identity_module(d: int = 2) -> ExperientialAffinity:
    m = ExperientialAffinity(embed_dim=d, key_dim=d)
    with torch.no_grad():
        m.query.weight.copy_(torch.eye(d))
        m.key.weight.copy_(torch.eye(d))
    return m


def test_masked_softmax_exact_and_empty_row():
    scores = torch.tensor([[0.0, math.log(3.0), 5.0], [1.0, 2.0, 3.0]])
    mask = torch.tensor([[True, True, False], [False, False, False]])
    out = masked_softmax(scores, mask)
    assert torch.allclose(out, torch.tensor([[0.25, 0.75, 0.0], [0.0, 0.0, 0.0]]))
    assert not torch.isnan(out).any()


def test_exact_values_with_mask():
    m = identity_module()
    d_k = 2
    target = torch.tensor([[1.0, 0.0]])
    objects = torch.tensor([[[1.0, 0.0], [0.0, 1.0], [2.0, 0.0]]])  # scores 1, 0, 2 (/ sqrt 2)
    mask = torch.tensor([[True, True, False]])
    out = m(target, objects, mask)
    e1, e0 = math.exp(1 / math.sqrt(d_k)), 1.0
    expected = torch.tensor([[e1 / (e1 + e0), e0 / (e1 + e0), 0.0]])
    assert torch.allclose(out, expected, atol=1e-6)
    # the masked object, although it scores highest, gets exactly 0
    assert out[0, 2].item() == 0.0


def test_empty_map_gives_zeros_and_finite_gradients():
    m = identity_module()
    target = torch.tensor([[1.0, 0.0], [0.0, 1.0]], requires_grad=True)
    objects = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    mask = torch.tensor([[False, False, False], [True, False, True]])
    out = m(target, objects, mask)
    assert torch.equal(out[0], torch.zeros(3))
    assert out[1].sum().item() == pytest.approx(1.0)
    (out * torch.arange(3.0)).sum().backward()
    assert torch.isfinite(target.grad).all()


def test_batched_shapes_and_shared_objects_agree():
    torch.manual_seed(0)
    B, N, D = 4, 5, 8
    m = ExperientialAffinity(D, key_dim=3)
    target = torch.randn(B, D)
    vocab = torch.randn(N, D)
    mask = torch.rand(B, N) > 0.3
    mask[:, 0] = True
    shared = m(target, vocab, mask)
    batched = m(target, vocab.expand(B, N, D), mask)
    assert shared.shape == (B, N)
    assert torch.allclose(shared, batched, atol=1e-6)
    assert torch.allclose(shared.sum(-1), torch.ones(B), atol=1e-6)
    for b in range(B):  # row by row equals the batch
        assert torch.allclose(m(target[b : b + 1], vocab, mask[b]), shared[b : b + 1], atol=1e-6)


def test_vocabulary_table_agrees_with_the_gathered_targets():
    """of_vocabulary: without the table exactly the module on the gathered targets; with it
    (the training update's form) the same values up to rounding, rows summing to 1."""
    torch.manual_seed(2)
    V, D, B = 6, 8, 20
    m = ExperientialAffinity(D, key_dim=4)
    vocab = torch.randn(V, D)
    target = torch.randint(0, V, (B,))
    mask = torch.rand(B, V) > 0.4
    mask[:, 0] = True
    direct = m(vocab[target], vocab, mask)
    assert torch.equal(m.of_vocabulary(vocab, target, mask), direct)
    table = m.of_vocabulary(vocab, target, mask, table=True)
    assert torch.allclose(table, direct, atol=1e-6)
    assert (table[~mask] == 0).all()
    with pytest.raises(ValueError, match="mask"):
        m.of_vocabulary(vocab, target, mask[:, :4], table=True)


def test_bad_shapes_raise():
    m = ExperientialAffinity(4)
    with pytest.raises(ValueError, match="target must be"):
        m(torch.zeros(4), torch.zeros(3, 4), torch.ones(3, dtype=torch.bool))
    with pytest.raises(ValueError, match="objects must be"):
        m(torch.zeros(1, 4), torch.zeros(3, 5), torch.ones(3, dtype=torch.bool))
    with pytest.raises(ValueError, match="batch of objects"):
        m(torch.zeros(2, 4), torch.zeros(3, 5, 4), torch.ones(3, 5, dtype=torch.bool))
    with pytest.raises(ValueError, match="mask has 2 objects"):
        m(torch.zeros(1, 4), torch.zeros(3, 4), torch.ones(1, 2, dtype=torch.bool))
    with pytest.raises(ValueError, match="positive"):
        ExperientialAffinity(0)
