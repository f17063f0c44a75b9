import dataclasses

import pytest
import torch

from loat_graph.policy.model import N_MEMORY, N_SCALARS, ZoneBatch, ZonePolicy

V, D, K = 6, 8, 4


def make_policy(affinity: str, seed: int = 0) -> ZonePolicy:
    torch.manual_seed(seed)
    emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
    rel = torch.eye(V)
    rel[0, 1] = 1.0  # object 1 is relevant to target 0
    return ZonePolicy(emb, rel, affinity=affinity, hidden=16, key_dim=8)


def make_batch(b: int, seed: int = 0, valid: torch.Tensor | None = None) -> ZoneBatch:
    g = torch.Generator().manual_seed(seed)
    feats = (torch.rand(b, K, V, generator=g) > 0.5).float()
    return ZoneBatch(
        features=feats,
        present=feats.amax(1) > 0,
        scalars=torch.rand(b, K, N_SCALARS + N_MEMORY, generator=g),
        adjacency=torch.ones(b, K, K),
        valid=torch.ones(b, K, dtype=torch.bool) if valid is None else valid,
        target=torch.zeros(b, dtype=torch.long),
        context=torch.rand(b, 3, generator=g),
    )


@pytest.mark.parametrize("affinity", ["none", "ea", "ga", "loat"])
def test_shapes_and_masking(affinity):
    pol = make_policy(affinity)
    valid = torch.tensor([[True, False, True, False], [False, False, False, True], [True] * 4])
    out = pol.act(make_batch(3, valid=valid), pol.initial_hidden(3))
    assert out.logits.shape == (3, K) and out.value.shape == (3,) and out.gamma.shape == (3, 1)
    assert out.hidden[0].shape == (3, 16) and out.affinity.shape == (3, V)
    assert torch.isinf(out.logits[~valid]).all() and valid[torch.arange(3), out.action].all()
    assert out.entropy[1].item() == pytest.approx(0.0, abs=1e-6)  # one valid zone
    assert torch.isfinite(out.log_prob).all()
    expected_gamma = {"none": 0.0, "ea": 0.0, "ga": 1.0}.get(affinity)
    if expected_gamma is not None:
        assert (out.gamma == expected_gamma).all()
    else:
        assert ((out.gamma > 0) & (out.gamma < 1)).all()
    if affinity != "none":
        present = make_batch(3).present
        assert torch.allclose(out.affinity.sum(-1), torch.ones(3))
        assert (out.affinity[~present] == 0).all()


def test_masked_entropy_has_finite_gradients():
    pol = make_policy("loat")
    valid = torch.tensor([[True, False, False, True]])
    out = pol.act(make_batch(1, valid=valid), pol.initial_hidden(1))
    (out.entropy.sum() + out.log_prob.sum() + out.value.sum()).backward()
    assert all(torch.isfinite(p.grad).all() for p in pol.parameters() if p.grad is not None)


def test_ga_only_uses_the_relevance_table():
    pol = make_policy("ga")
    b = make_batch(1)
    b = ZoneBatch(
        **{**b.__dict__, "present": torch.tensor([[True, True, True, False, False, False]])}
    )
    a_f, gamma = pol.affinities(b, pol.initial_hidden(1)[0])
    assert a_f.tolist() == [[0.5, 0.5, 0.0, 0.0, 0.0, 0.0]]  # S(0,0) = S(0,1) = 1 over 3 present
    assert gamma.item() == 1.0


@pytest.mark.parametrize("mode", ["none", "ea", "ga", "loat"])
def test_batched_sequence_equals_step_by_step_with_resets(mode):
    """evaluate_actions (resets inline; the encoder batched over T x B where it does not read
    the LSTM state) agrees with act() run step by step, resetting the LSTM by hand where an
    episode starts (habitat-baselines' RNN test)."""
    pol = make_policy(mode)
    T, B = 5, 3
    obs = [make_batch(B, seed=t) for t in range(T)]
    actions = torch.randint(0, K, (T, B), generator=torch.Generator().manual_seed(1))
    starts = torch.tensor([[1, 1, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 0, 0]])
    batched = pol.evaluate_actions(obs, actions, pol.initial_hidden(B), starts)
    for b in range(B):
        h = pol.initial_hidden(1)
        for t in range(T):
            if starts[t, b]:
                h = pol.initial_hidden(1)
            one = obs[t].index(slice(b, b + 1))
            logits, value, h, gamma, *_ = pol._forward(one, h)
            log_p = torch.log_softmax(logits, -1)[0, actions[t, b]]
            assert torch.allclose(batched.log_prob[t, b], log_p, atol=1e-5)
            assert torch.allclose(batched.logits[t, b], logits[0], atol=1e-5)
            assert torch.allclose(batched.value[t, b], value[0], atol=1e-5)
            assert torch.allclose(batched.gamma[t, b], gamma[0], atol=1e-6)


@pytest.mark.parametrize("mode", ["none", "loat"])
def test_a_stacked_sequence_equals_its_list(mode):
    """The trainer hands evaluate_actions the T batches stacked time-major (T * B rows)."""
    pol = make_policy(mode)
    T, B = 4, 3
    obs = [make_batch(B, seed=t) for t in range(T)]
    actions = torch.randint(0, K, (T, B), generator=torch.Generator().manual_seed(2))
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[0] = True
    listed = pol.evaluate_actions(obs, actions, pol.initial_hidden(B), starts)
    stacked = pol.evaluate_actions(ZoneBatch.stack(obs), actions, pol.initial_hidden(B), starts)
    assert torch.equal(listed.log_prob, stacked.log_prob)
    assert torch.equal(listed.value, stacked.value)


def test_actor_scores_each_node_joined_with_the_lstm_state():
    """_heads splits the actor's first layer as [W_x, W_h]; it is the actor of [x_m; h]."""
    pol = make_policy("none")
    x, h = torch.randn(2, K, 16), torch.randn(2, 16)
    valid = torch.ones(2, K, dtype=torch.bool)
    logits, _ = pol._heads(x, h, torch.randn(2, 32), valid, make_batch(2))
    joined = torch.cat([x, h[:, None, :].expand(-1, K, -1)], -1)
    assert torch.allclose(logits, pol.actor(joined).squeeze(-1), atol=1e-5)


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match="unknown affinity"):
        make_policy("hoz")
    with pytest.raises(ValueError, match="relevance must be"):
        ZonePolicy(torch.zeros(V, D), torch.zeros(V, V + 1))


def test_zone_memory_is_read_only_by_a_policy_built_with_it():
    b = make_batch(2)
    other = ZoneBatch(**{**b.__dict__, "scalars": b.scalars.clone()})
    other.scalars[..., N_SCALARS:] = torch.rand(2, K, N_MEMORY)  # another episode memory
    plain = make_policy("none")
    with torch.no_grad():
        h = plain.initial_hidden(2)
        assert torch.equal(plain.act(b, h).logits, plain.act(other, h).logits)
        torch.manual_seed(0)
        emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
        mem = ZonePolicy(emb, torch.eye(V), affinity="none", hidden=16, zone_memory=True)
        assert mem.scalars_in.in_features == plain.scalars_in.in_features + N_MEMORY
        assert not torch.equal(mem.act(b, h).logits, mem.act(other, h).logits)


@pytest.mark.parametrize("switch", ["fresh_first", "target_blind", "prior_relative"])
def test_checkpoints_keep_the_switches(tmp_path, switch):
    """A boolean policy switch is recorded in the checkpoint's architecture only when on (so
    older checkpoints read unchanged) and comes back from it."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.build import PolicyConfig, build_policy
    from loat_graph.policy.checkpoint import read_checkpoint, save_checkpoint

    for on in (False, True):
        cfg = RunConfig(policy=PolicyConfig(**{switch: on}))
        model = build_policy(cfg.policy)
        arch = ZoneMethod.architecture(ZoneMethod.__new__(ZoneMethod), model)
        assert (switch in arch) == on
        ck = save_checkpoint(tmp_path / f"m{on}.pt", model, arch, cfg.to_dict(), {})
        assert getattr(ZoneMethod.model_from_checkpoint(read_checkpoint(ck)), switch) == on


def test_the_pooled_node_states_are_the_mean_and_max_over_the_valid_zones():
    """The max pooling zeroes the padded zones instead of masking them with -inf (node states
    are >= 0); it must still be the max over the valid zones only."""
    pol = make_policy("none")
    valid = torch.tensor([[True, False, True, False], [False, False, False, True], [True] * 4])
    batch = make_batch(3, valid=valid)
    x, _, pooled, _, _ = pol._encode(batch, pol.initial_hidden(3)[0])
    assert (x >= 0).all()
    m = valid[:, :, None]
    mean = (x * m).sum(1) / m.sum(1)
    top = x.masked_fill(~m, float("-inf")).amax(1)
    torch.testing.assert_close(pooled, torch.cat([mean, top], -1))


@pytest.mark.parametrize("affinity", ["none", "loat"])
def test_the_evidence_feature_is_the_affinity_weighted_sum_of_the_zone_features(affinity):
    """The derived scalar after the zone's own ones is 10 * sum_o f_{k,o} A_F[o] (A_F uniform
    over the present objects for HOZ), and the next one the number of objects the zone records
    / 10, read from the input of the scalar layer. The features are fractional frequencies (an
    online update's), so the count is of f > 0, not the sum of f."""
    pol = make_policy(affinity)
    batch = make_batch(3)
    g = torch.Generator().manual_seed(1)
    frac = batch.features * (0.1 + 0.9 * torch.rand(batch.features.shape, generator=g))
    batch = dataclasses.replace(batch, features=frac)
    seen = []
    pol.scalars_in.register_forward_hook(lambda mod, inp, out: seen.append(inp[0]))
    out = pol.act(batch, pol.initial_hidden(3))
    derived = seen[0]
    if affinity == "none":
        present = batch.present.float()
        weights = present / present.sum(-1, keepdim=True)
    else:
        weights = out.affinity
    expected = 10.0 * torch.einsum("bkv,bv->bk", batch.features, weights)
    torch.testing.assert_close(derived[..., pol.n_scalars], expected)
    count = (batch.features > 0).float().sum(-1) / 10.0
    torch.testing.assert_close(derived[..., pol.n_scalars + 1], count)


def test_the_gnn_layers_are_pyg_dense_gcn_conv_with_the_adjacency_normalised_once():
    """The encoder normalises the adjacency once (``gcn_adjacency``) and applies each layer's
    weights itself: the node states must be those of ``DenseGCNConv.forward`` layer by layer,
    on weighted edges with a non-zero diagonal (which the self-loops overwrite) and an isolated
    zone (degree clamped), with non-zero biases (PyG starts them at 0)."""
    pol = make_policy("loat")
    with torch.no_grad():
        for conv in pol.gnn:
            conv.bias.normal_()
    batch = make_batch(3)
    g = torch.Generator().manual_seed(2)
    adj = torch.rand(3, K, K, generator=g)
    adj = (adj + adj.transpose(1, 2)) / 2
    adj[0, 1, :], adj[0, :, 1] = 0.0, 0.0
    batch = dataclasses.replace(batch, adjacency=adj)
    x0 = []
    hook = pol.gnn[0].lin.register_forward_hook(lambda mod, inp, out: x0.append(inp[0]))
    x = pol._encode(batch, pol.initial_hidden(3)[0])[0]
    hook.remove()
    ref = x0[0]
    for conv in pol.gnn:
        ref = torch.relu(conv(ref, adj)) + ref
    torch.testing.assert_close(x, ref, rtol=0, atol=0)
