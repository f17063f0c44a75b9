import pytest
import torch

from loat_graph.a3c.returns import a3c_loss, discounted_returns, gae


def test_discounted_returns_by_hand():
    r = torch.tensor([1.0, 0.0, 2.0])
    # R2 = 2 + 0.5 * 4 = 4; R1 = 0 + 0.5 * 4 = 2; R0 = 1 + 0.5 * 2 = 2
    assert discounted_returns(r, 4.0, 0.5).tolist() == [2.0, 2.0, 4.0]
    assert discounted_returns(r, 0.0, 1.0).tolist() == [3.0, 2.0, 2.0]


def test_gae_by_hand_and_tau_one_is_n_step_advantage():
    r = torch.tensor([1.0, 0.0, 2.0])
    v = torch.tensor([0.5, 1.0, 1.5])
    # deltas: 1 + 0.5*1 - 0.5 = 1.0; 0 + 0.5*1.5 - 1 = -0.25; 2 + 0.5*4 - 1.5 = 2.5
    # A2 = 2.5; A1 = -0.25 + 0.5*0.5*2.5 = 0.375; A0 = 1 + 0.25*0.375 = 1.09375
    assert gae(r, v, 4.0, gamma=0.5, tau=0.5).tolist() == pytest.approx([1.09375, 0.375, 2.5])
    ret = discounted_returns(r, 4.0, 0.5)
    assert gae(r, v, 4.0, gamma=0.5, tau=1.0).tolist() == pytest.approx((ret - v).tolist())


def test_a3c_loss_by_hand():
    lp = torch.tensor([-1.0, -2.0], requires_grad=True)
    v = torch.tensor([1.0, 2.0], requires_grad=True)
    ent = torch.tensor([0.5, 0.25])
    r = torch.tensor([1.0, 3.0])
    loss = a3c_loss(
        lp, v, ent, r, bootstrap=0.0, gamma=1.0, tau=1.0, entropy_coef=0.1, value_coef=0.5
    )
    # returns [4, 3]; advantages [3, 1]; policy = -(-1*3 + -2*1) - 0.1*0.75 = 5 - 0.075
    assert loss.policy.item() == pytest.approx(4.925)
    # value = 0.5 * ((4-1)^2 + (3-2)^2) = 5; total = 4.925 + 0.5 * 5
    assert loss.value.item() == pytest.approx(5.0)
    assert loss.total.item() == pytest.approx(7.425)
    loss.total.backward()
    assert lp.grad.tolist() == pytest.approx([-3.0, -1.0])  # advantages are constants
    assert v.grad.tolist() == pytest.approx([-1.5, -0.5])  # 0.5 * 0.5 * 2 * (V - R)


def test_episode_ends_stop_bootstrapping_and_streams_are_independent():
    r = torch.tensor([[1.0, 1.0], [2.0, 0.0], [0.0, 3.0]])  # (T=3, B=2)
    dones = torch.tensor([[False, False], [True, False], [False, False]])
    boot = torch.tensor([10.0, 10.0])
    ret = discounted_returns(r, boot, 0.5, dones)
    # stream 0: episode ends at t=1 -> R1 = 2, R0 = 1 + 0.5*2 = 2; t=2 starts anew: R2 = 0 + 5
    # stream 1: R2 = 3 + 5 = 8, R1 = 0 + 4 = 4, R0 = 1 + 2 = 3
    assert ret.tolist() == [[2.0, 3.0], [2.0, 4.0], [5.0, 8.0]]
    v = torch.zeros(3, 2)
    assert gae(r, v, boot, 0.5, 1.0, dones).tolist() == ret.tolist()
    single = discounted_returns(r[:, 1], 10.0, 0.5)
    assert single.tolist() == ret[:, 1].tolist()
    loss = a3c_loss(torch.zeros(3, 2), v, torch.zeros(3, 2), r, boot, 0.5, 1.0, 0.0, 1.0, dones)
    assert loss.value.item() == pytest.approx(0.5 * float((ret**2).sum()))
