"""``model.prior_relative``: the trunk reads each zone's target prior relative to the
decision's largest. Scaling every zone's prior by one factor (a pose model more or less
confident about a whole class) leaves such a policy's outputs unchanged, as it leaves the
potential rules' choice, while the default policy, which reads the value, changes; checkpoints
keep the setting (tests/policy/test_model.py)."""

from __future__ import annotations

import pytest
import torch

from loat_graph.policy.model import PRIOR_COLUMN, ZonePolicy, relative_prior
from tests.policy.test_model import D, V, make_batch


def _policy(relative: bool) -> ZonePolicy:
    torch.manual_seed(0)
    emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
    return ZonePolicy(
        emb, torch.eye(V), affinity="ga", hidden=16, key_dim=8, prior_relative=relative
    )


def _scaled(batch, factor: float):  # noqa: ANN001, ANN202 - ZoneBatch
    scalars = batch.scalars.clone()
    scalars[..., PRIOR_COLUMN] *= factor
    return type(batch)(**{**batch.__dict__, "scalars": scalars})


@pytest.mark.parametrize("relative", [True, False])
def test_a_relative_policy_does_not_see_a_common_scale_of_the_prior(relative):
    pol, batch = _policy(relative), make_batch(3)
    with torch.no_grad():
        h = pol.initial_hidden(3)
        a, b = (
            pol.act(batch, h, deterministic=True),
            pol.act(_scaled(batch, 0.25), h, deterministic=True),
        )
    same = torch.allclose(a.logits, b.logits, atol=1e-6) and torch.allclose(
        a.value, b.value, atol=1e-6
    )
    assert same == relative


def test_relative_prior_divides_by_the_largest_zone_and_leaves_the_rest():
    batch = make_batch(2)
    sc = batch.scalars.clone()
    sc[1, :, PRIOR_COLUMN] = 0.0  # no zone with any prior: stays 0, not NaN
    out = relative_prior(sc)
    assert torch.equal(out[..., :PRIOR_COLUMN], sc[..., :PRIOR_COLUMN])
    assert torch.equal(out[..., PRIOR_COLUMN + 1 :], sc[..., PRIOR_COLUMN + 1 :])
    p = sc[0, :, PRIOR_COLUMN]
    torch.testing.assert_close(out[0, :, PRIOR_COLUMN], p / p.max())
    assert torch.equal(out[1, :, PRIOR_COLUMN], torch.zeros_like(p))
