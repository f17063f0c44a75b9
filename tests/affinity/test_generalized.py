"""Generalized affinities (eq. 3): normalisation over present objects and the empty cases."""

from __future__ import annotations

import pytest
import torch

from loat_graph.affinity.generalized import generalized_affinity


def test_normalised_over_present_relevant_objects():
    s = torch.tensor([[1.0, 0.0, 1.0, 1.0]])
    mask = torch.tensor([[True, True, True, False]])  # the 4th is relevant but absent
    assert torch.equal(generalized_affinity(s, mask), torch.tensor([[0.5, 0.0, 0.5, 0.0]]))


def test_no_relevant_object_present_is_uniform_and_empty_map_is_zero():
    s = torch.tensor([[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 0.0, 0.0]])
    mask = torch.tensor([[True, True, True, False], [False, False, False, False]])
    out = generalized_affinity(s, mask)
    third = 1.0 / 3.0
    assert torch.allclose(out, torch.tensor([[third, third, third, 0.0], [0.0, 0.0, 0.0, 0.0]]))


def test_unbatched_and_errors():
    out = generalized_affinity(torch.tensor([0.0, 1.0]), torch.tensor([True, True]))
    assert torch.equal(out, torch.tensor([0.0, 1.0]))
    with pytest.raises(ValueError, match="same shape"):
        generalized_affinity(torch.zeros(2, 3), torch.ones(2, 2, dtype=torch.bool))
    with pytest.raises(ValueError, match="non-negative"):
        generalized_affinity(torch.tensor([-1.0, 1.0]), torch.tensor([True, True]))
