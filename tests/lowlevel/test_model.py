import pytest
import torch

from loat_graph.lowlevel.model import NO_ACTION, LowLevelInput, LowLevelPolicy, stack_inputs
from loat_graph.lowlevel.subgoal import N_SUBGOAL_SCALARS
from loat_graph.sim.grid import N_ACTIONS

V, D, H = 5, 4, 8


def policy(subgoal: bool = False) -> LowLevelPolicy:
    torch.manual_seed(0)
    return LowLevelPolicy(torch.randn(V, D), hidden=H, subgoal=subgoal, embed=16)


def inputs(b: int, subgoal: bool = False, seed: int = 0) -> LowLevelInput:
    g = torch.Generator().manual_seed(seed)
    sg = torch.rand(b, V, generator=g)
    return LowLevelInput(
        detected=(torch.rand(b, V, generator=g) < 0.5).float(),
        target=torch.randint(V, (b,), generator=g),
        prev_action=torch.randint(N_ACTIONS + 1, (b,), generator=g),
        subgoal=sg / sg.sum(-1, keepdim=True) if subgoal else None,
        subgoal_scalars=torch.rand(b, N_SUBGOAL_SCALARS, generator=g) if subgoal else None,
    )


@pytest.mark.parametrize("subgoal", [False, True])
def test_act_shapes(subgoal):
    model = policy(subgoal)
    out = model.act(inputs(3, subgoal), model.initial_hidden(3))
    assert out.action.shape == out.log_prob.shape == out.entropy.shape == out.value.shape == (3,)
    assert out.logits.shape == (3, N_ACTIONS)
    assert out.hidden[0].shape == out.hidden[1].shape == (3, H)
    assert ((out.action >= 0) & (out.action < N_ACTIONS)).all()
    assert torch.allclose(
        out.log_prob, torch.log_softmax(out.logits, -1).gather(1, out.action[:, None])[:, 0]
    )


def test_deterministic_is_argmax_and_initial_policy_is_near_uniform():
    model = policy()
    out = model.act(inputs(4), model.initial_hidden(4), deterministic=True)
    assert torch.equal(out.action, out.logits.argmax(-1))
    # SAVN's actor init (std 0.01): the first policy is close to uniform over the six actions
    assert torch.allclose(
        out.entropy, torch.full((4,), torch.log(torch.tensor(6.0)).item()), atol=1e-3
    )


def test_sampling_follows_the_distribution():
    model = policy()
    with torch.no_grad():
        model.heads.bias[:N_ACTIONS] = torch.tensor([0.0, 0.0, 2.0, 0.0, 0.0, -20.0])
    x = stack_inputs([inputs(1)] * 4000)
    g = torch.Generator().manual_seed(1)
    out = model.act(x, model.initial_hidden(4000), generator=g)
    freq = torch.bincount(out.action, minlength=N_ACTIONS).float() / 4000
    p = torch.softmax(out.logits[0], -1)
    assert torch.allclose(freq, p, atol=0.03)
    assert freq[N_ACTIONS - 1] == 0


def test_subgoal_model_refuses_savn_inputs():
    model = policy(subgoal=True)
    with pytest.raises(ValueError, match="subgoal inputs"):
        model.act(inputs(1, subgoal=False), model.initial_hidden(1))


def test_wrong_vocabulary_is_refused():
    model = policy()
    x = inputs(1)
    bad = LowLevelInput(torch.zeros(1, V + 1), x.target, x.prev_action)
    with pytest.raises(ValueError, match="categories"):
        model.act(bad, model.initial_hidden(1))


@pytest.mark.parametrize("subgoal", [False, True])
def test_sequence_pass_matches_step_by_step(subgoal):
    """The training path (one nn.LSTM call over the rollout) gives the numbers of T act calls."""
    model = policy(subgoal)
    steps = [inputs(1, subgoal, seed=t) for t in range(7)]
    h0 = (torch.randn(1, H), torch.randn(1, H))
    hidden, acts, logp, ent, val = h0, [], [], [], []
    for x in steps:
        out = model.act(x, hidden)
        hidden = out.hidden
        acts.append(int(out.action[0]))
        logp.append(out.log_prob[0])
        ent.append(out.entropy[0])
        val.append(out.value[0])
    ev = model.evaluate_sequence(stack_inputs(steps), h0, torch.tensor(acts))
    assert ev.log_prob.shape == ev.value.shape == ev.entropy.shape == (7,)
    assert torch.allclose(ev.log_prob, torch.stack(logp), atol=1e-5)
    assert torch.allclose(ev.entropy, torch.stack(ent), atol=1e-5)
    assert torch.allclose(ev.value, torch.stack(val), atol=1e-5)
    assert torch.allclose(ev.hidden[0], hidden[0], atol=1e-5)
    assert torch.allclose(ev.hidden[1], hidden[1], atol=1e-5)


def test_gradients_reach_every_parameter():
    model = policy(subgoal=True)
    steps = [inputs(1, True, seed=t) for t in range(3)]
    ev = model.evaluate_sequence(
        stack_inputs(steps), model.initial_hidden(1), torch.tensor([0, 5, NO_ACTION - 1])
    )
    (ev.log_prob.sum() + ev.value.sum()).backward()
    for name, p in model.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
