"""Returns, advantages and the A3C loss as documented pure functions (Mnih et al. 2016, with
generalized advantage estimation, Schulman et al. 2016, as in SAVN/HOZ's ``a3c_loss``).

All functions take time-major tensors, (T,) for one episode stream or (T, B) for B streams
stepped together; ``dones[t]`` marks that an episode ended at step t, so nothing after it is
bootstrapped into step t (``(1 - done) * ...``, as cleanrl writes it).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def _discount(gamma: float | torch.Tensor, rewards: torch.Tensor) -> torch.Tensor:
    """The per-step discount as a (T, *) tensor: a float for every step, or already (T, *)
    (semi-MDP: gamma ** k_t for a decision that took k_t low-level actions)."""
    return torch.as_tensor(gamma, dtype=rewards.dtype) * torch.ones_like(rewards)


def _not_done(rewards: torch.Tensor, dones: torch.Tensor | None) -> torch.Tensor:
    if dones is None:
        return torch.ones_like(rewards)
    return 1.0 - dones.to(rewards.dtype)


def discounted_returns(
    rewards: torch.Tensor,
    bootstrap: float | torch.Tensor,
    gamma: float | torch.Tensor,
    dones: torch.Tensor | None = None,
) -> torch.Tensor:
    """R_t = r_t + gamma_t * (1 - done_t) * R_{t+1}, with R_T = ``bootstrap`` (the critic's value
    of the state after the rollout; ignored for a stream whose last step ended an episode).
    ``gamma`` is a float, or (T, *) per-step discounts (semi-MDP: gamma ** k_t).

    Shapes: rewards, dones (T, *) and bootstrap (*) -> (T, *).
    """
    keep = _not_done(rewards, dones) * _discount(gamma, rewards)
    out = torch.empty_like(rewards)
    running = torch.as_tensor(bootstrap, dtype=rewards.dtype) * torch.ones_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + keep[t] * running
        out[t] = running
    return out


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    bootstrap: float | torch.Tensor,
    gamma: float | torch.Tensor,
    tau: float,
    dones: torch.Tensor | None = None,
) -> torch.Tensor:
    """Generalized advantage estimates:
    delta_t = r_t + gamma_t * (1 - done_t) * V_{t+1} - V_t,
    A_t = delta_t + gamma_t * tau * (1 - done_t) * A_{t+1},  V_T = bootstrap.
    With tau = 1 (HOZ's default), A_t = R_t - V_t, the n-step advantage. ``gamma``: a float or
    (T, *) per-step discounts (semi-MDP).

    Shapes: rewards, values, dones (T, *) and bootstrap (*) -> (T, *).
    """
    keep = _not_done(rewards, dones) * _discount(gamma, rewards)
    values = values.detach()
    boot = torch.as_tensor(bootstrap, dtype=values.dtype) * torch.ones_like(values[0])
    nxt = torch.cat([values[1:], boot[None]])
    deltas = rewards + keep * nxt - values
    out = torch.empty_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + tau * keep[t] * running
        out[t] = running
    return out


@dataclass(frozen=True)
class A3CLoss:
    total: torch.Tensor
    policy: torch.Tensor
    value: torch.Tensor
    entropy: torch.Tensor


def a3c_loss(
    log_probs: torch.Tensor,
    values: torch.Tensor,
    entropies: torch.Tensor,
    rewards: torch.Tensor,
    bootstrap: float | torch.Tensor,
    gamma: float | torch.Tensor = 0.99,
    tau: float = 1.0,
    entropy_coef: float = 0.01,
    value_coef: float = 0.5,
    dones: torch.Tensor | None = None,
    reduction: str = "sum",
) -> A3CLoss:
    """The A3C loss of one rollout (sums over its steps and streams, as SAVN/HOZ):

    policy = -sum_t log pi(a_t) * A_t - entropy_coef * sum_t H_t
    value  = 0.5 * sum_t (R_t - V_t)^2
    total  = policy + value_coef * value

    ``reduction="mean"`` averages over steps and streams instead (A2C, as cleanrl and
    stable-baselines write it), so the learning rate does not scale with the batch.

    Shapes: log_probs, values, entropies, rewards, dones (T, *); bootstrap (*).
    """
    returns = discounted_returns(rewards, bootstrap, gamma, dones)
    adv = gae(rewards, values, bootstrap, gamma, tau, dones)
    return policy_value_loss(
        log_probs, adv, returns, values, entropies, entropy_coef, value_coef, reduction
    )


def policy_value_loss(
    log_probs: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    values: torch.Tensor,
    entropies: torch.Tensor,
    entropy_coef: float,
    value_coef: float,
    reduction: str = "sum",
) -> A3CLoss:
    """The actor-critic loss from given advantages and returns (shared by A3C and A2C).

    Shapes: every argument (T, *) (or any one shape)."""
    if reduction not in ("sum", "mean"):
        raise ValueError(f"reduction={reduction!r}: expected 'sum' or 'mean'")
    red = torch.sum if reduction == "sum" else torch.mean
    value_loss = 0.5 * red((returns - values).pow(2))
    entropy = red(entropies)
    policy_loss = -red(log_probs * advantages.detach()) - entropy_coef * entropy
    return A3CLoss(policy_loss + value_coef * value_loss, policy_loss, value_loss, entropy)


def ppo_loss(
    log_probs: torch.Tensor,
    old_log_probs: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    values: torch.Tensor,
    entropies: torch.Tensor,
    clip: float = 0.2,
    entropy_coef: float = 0.01,
    value_coef: float = 0.5,
    normalize_advantages: bool = True,
) -> A3CLoss:
    """PPO's clipped surrogate (Schulman et al. 2017, as cleanrl's ``ppo.py``), means over the
    minibatch:

    ratio = exp(log pi(a) - log pi_old(a)),  A normalised to mean 0, std 1 (if asked)
    policy = -mean(min(ratio * A, clip(ratio, 1 - clip, 1 + clip) * A)) - entropy_coef * mean(H)
    value  = 0.5 * mean((R - V)^2);  total = policy + value_coef * value

    Shapes: every argument of one shape (T, B) or (M,).
    """
    adv = advantages.detach()
    if normalize_advantages and adv.numel() > 1:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = (log_probs - old_log_probs.detach()).exp()
    surrogate = torch.min(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv)
    entropy = entropies.mean()
    policy_loss = -surrogate.mean() - entropy_coef * entropy
    value_loss = 0.5 * (returns.detach() - values).pow(2).mean()
    return A3CLoss(policy_loss + value_coef * value_loss, policy_loss, value_loss, entropy)
