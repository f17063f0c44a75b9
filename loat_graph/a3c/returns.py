"""Returns, advantages and the A3C loss as documented pure functions (Mnih et al. 2016, with
generalized advantage estimation, Schulman et al. 2016, as in SAVN/HOZ's ``a3c_loss``).

All functions take time-major tensors, (T,) for one episode stream or (T, B) for B streams
stepped together; ``dones[t]`` marks that an episode ended at step t, so nothing after it is
bootstrapped into step t (``(1 - done) * ...``, as cleanrl writes it).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def _not_done(rewards: torch.Tensor, dones: torch.Tensor | None) -> torch.Tensor:
    if dones is None:
        return torch.ones_like(rewards)
    return 1.0 - dones.to(rewards.dtype)


def discounted_returns(rewards: torch.Tensor, bootstrap: float | torch.Tensor, gamma: float,
                       dones: torch.Tensor | None = None) -> torch.Tensor:
    """R_t = r_t + gamma * (1 - done_t) * R_{t+1}, with R_T = ``bootstrap`` (the critic's value
    of the state after the rollout; ignored for a stream whose last step ended an episode).

    Shapes: rewards, dones (T, *) and bootstrap (*) -> (T, *).
    """
    keep = _not_done(rewards, dones)
    out = torch.empty_like(rewards)
    running = torch.as_tensor(bootstrap, dtype=rewards.dtype) * torch.ones_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * keep[t] * running
        out[t] = running
    return out


def gae(rewards: torch.Tensor, values: torch.Tensor, bootstrap: float | torch.Tensor,
        gamma: float, tau: float, dones: torch.Tensor | None = None) -> torch.Tensor:
    """Generalized advantage estimates:
    delta_t = r_t + gamma * (1 - done_t) * V_{t+1} - V_t,
    A_t = delta_t + gamma * tau * (1 - done_t) * A_{t+1},  V_T = bootstrap.
    With tau = 1 (HOZ's default), A_t = R_t - V_t, the n-step advantage.

    Shapes: rewards, values, dones (T, *) and bootstrap (*) -> (T, *).
    """
    keep = _not_done(rewards, dones)
    values = values.detach()
    boot = torch.as_tensor(bootstrap, dtype=values.dtype) * torch.ones_like(values[0])
    nxt = torch.cat([values[1:], boot[None]])
    deltas = rewards + gamma * keep * nxt - values
    out = torch.empty_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * tau * keep[t] * running
        out[t] = running
    return out


@dataclass(frozen=True)
class A3CLoss:
    total: torch.Tensor
    policy: torch.Tensor
    value: torch.Tensor
    entropy: torch.Tensor


def a3c_loss(log_probs: torch.Tensor, values: torch.Tensor, entropies: torch.Tensor,
             rewards: torch.Tensor, bootstrap: float | torch.Tensor, gamma: float = 0.99,
             tau: float = 1.0, entropy_coef: float = 0.01, value_coef: float = 0.5,
             dones: torch.Tensor | None = None) -> A3CLoss:
    """The A3C loss of one rollout (sums over its steps and streams, as SAVN/HOZ):

    policy = -sum_t log pi(a_t) * A_t - entropy_coef * sum_t H_t
    value  = 0.5 * sum_t (R_t - V_t)^2
    total  = policy + value_coef * value

    Shapes: log_probs, values, entropies, rewards, dones (T, *); bootstrap (*).
    """
    returns = discounted_returns(rewards, bootstrap, gamma, dones)
    adv = gae(rewards, values, bootstrap, gamma, tau, dones)
    value_loss = 0.5 * (returns - values).pow(2).sum()
    entropy = entropies.sum()
    policy_loss = -(log_probs * adv).sum() - entropy_coef * entropy
    return A3CLoss(policy_loss + value_coef * value_loss, policy_loss, value_loss, entropy)
