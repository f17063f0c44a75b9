"""``model.target_blind``: the trunk does not read the target's text embedding. With HOZ's
uniform affinity a blind policy's output depends on the target only through the per-zone
scalars, so two targets with the same batch give the same logits and values, while the default
policy tells them apart; checkpoints keep the setting (tests/policy/test_model.py)."""

from __future__ import annotations

import pytest
import torch

from loat_graph.policy.model import ZonePolicy
from tests.policy.test_model import D, V, make_batch


def _policy(affinity: str, blind: bool) -> ZonePolicy:
    torch.manual_seed(0)
    emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
    return ZonePolicy(
        emb, torch.eye(V), affinity=affinity, hidden=16, key_dim=8, target_blind=blind
    )


def _two_targets(pol: ZonePolicy):
    batch = make_batch(2)
    batch = type(batch)(**{**batch.__dict__, "target": torch.tensor([0, 1])})
    same = type(batch)(**{k: v[:1].expand(2, *v.shape[1:]) for k, v in batch.__dict__.items()})
    same = type(batch)(**{**same.__dict__, "target": torch.tensor([0, 1])})
    out = pol.act(same, pol.initial_hidden(2), deterministic=True)
    return out.logits, out.value


def test_a_blind_hoz_policy_does_not_tell_targets_apart():
    logits, value = _two_targets(_policy("none", blind=True))
    torch.testing.assert_close(logits[0], logits[1])
    torch.testing.assert_close(value[0], value[1])
    # The default trunk reads the target's embedding, so the same batch differs by target.
    logits, value = _two_targets(_policy("none", blind=False))
    assert not torch.allclose(logits[0], logits[1])


def test_a_blind_affinity_policy_still_reads_the_target_through_its_affinities():
    # G.A.: the relevance table's row of the target weights the zones' evidence and nodes.
    logits, _ = _two_targets(_policy("ga", blind=True))
    assert not torch.allclose(logits[0], logits[1])


def test_the_blind_trunk_trains_and_its_target_weights_get_no_gradient():
    pol = _policy("none", blind=True)
    batch = make_batch(3)
    out = pol.act(batch, pol.initial_hidden(3))
    (out.log_prob.sum() + out.value.sum()).backward()
    assert pol.target_nodes.weight.grad is None or not pol.target_nodes.weight.grad.any()
    assert pol.target_nodes.bias.grad is not None and pol.target_nodes.bias.grad.any()


@pytest.mark.parametrize("affinity", ["none", "ga"])
def test_the_blind_trunk_is_the_sighted_trunk_given_a_zero_target_embedding(affinity):
    """The blind node input is computed as one folded projection of the vocabulary; it must be
    the sighted trunk's two projections and target rows when the target's embedding is zero
    (the target absent from the map, so its vocabulary row is never read; H.O.Z. and G.A., whose
    affinities do not read the embedding)."""
    blind = _policy(affinity, blind=True)
    sighted = _policy(affinity, blind=False)
    sighted.load_state_dict(blind.state_dict())
    with torch.no_grad():
        sighted.embeddings[0] = 0.0
    batch = make_batch(3)
    feats = batch.features.clone()
    feats[..., 0] = 0.0  # target 0 is recorded nowhere
    batch = type(batch)(**{**batch.__dict__, "features": feats, "present": feats.amax(1) > 0})
    a = blind.act(batch, blind.initial_hidden(3), deterministic=True)
    b = sighted.act(batch, sighted.initial_hidden(3), deterministic=True)
    torch.testing.assert_close(a.logits, b.logits, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(a.value, b.value, atol=1e-5, rtol=1e-5)
