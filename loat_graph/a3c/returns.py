"""Returns, advantages and the A3C loss as documented pure functions (Mnih et al. 2016, with
generalized advantage estimation, Schulman et al. 2016, as in SAVN/HOZ's ``a3c_loss``)."""

from __future__ import annotations

from dataclasses import dataclass

import torch


def discounted_returns(rewards: torch.Tensor, bootstrap: float | torch.Tensor, gamma: float,
                       ) -> torch.Tensor:
    """R_t = r_t + gamma * R_{t+1}, with R_T = ``bootstrap`` (0 after a terminal state).

    Shapes: rewards (T,) -> (T,).
    """
    out = torch.empty_like(rewards)
    running = torch.as_tensor(bootstrap, dtype=rewards.dtype)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running
        out[t] = running
    return out


def gae(rewards: torch.Tensor, values: torch.Tensor, bootstrap: float | torch.Tensor,
        gamma: float, tau: float) -> torch.Tensor:
    """Generalized advantage estimates:
    delta_t = r_t + gamma * V_{t+1} - V_t,  A_t = delta_t + gamma * tau * A_{t+1}, V_T = bootstrap.
    With tau = 1 (HOZ's default), A_t = R_t - V_t, the n-step advantage.

    Shapes: rewards (T,), values (T,) -> (T,).
    """
    values = values.detach()
    nxt = torch.cat([values[1:], torch.as_tensor(bootstrap, dtype=values.dtype).reshape(1)])
    deltas = rewards + gamma * nxt - values
    out = torch.empty_like(rewards)
    running = torch.zeros((), dtype=rewards.dtype)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + gamma * tau * running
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
             tau: float = 1.0, entropy_coef: float = 0.01, value_coef: float = 0.5) -> A3CLoss:
    """The A3C loss of one rollout (sums over its T steps, as SAVN/HOZ):

    policy = -sum_t log pi(a_t) * A_t - entropy_coef * sum_t H_t
    value  = 0.5 * sum_t (R_t - V_t)^2
    total  = policy + value_coef * value

    Shapes: log_probs, values, entropies, rewards (T,).
    """
    returns = discounted_returns(rewards, bootstrap, gamma)
    adv = gae(rewards, values, bootstrap, gamma, tau)
    value_loss = 0.5 * (returns - values).pow(2).sum()
    entropy = entropies.sum()
    policy_loss = -(log_probs * adv).sum() - entropy_coef * entropy
    return A3CLoss(policy_loss + value_coef * value_loss, policy_loss, value_loss, entropy)
