"""Adam whose moment estimates live in shared memory, for asynchronous workers (as in
SAVN/HOZ's ``SharedAdam``): every worker steps the same optimizer state."""

from __future__ import annotations

import math

import torch


class SharedAdam(torch.optim.Optimizer):
    """Adam (Kingma & Ba 2015) with ``share_memory()`` state; amsgrad off, as HOZ."""

    def __init__(
        self,
        params,
        lr: float = 1e-4,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        weight_decay: float = 0.0,
    ) -> None:
        super().__init__(params, dict(lr=lr, betas=betas, eps=eps, weight_decay=weight_decay))
        for group in self.param_groups:
            for p in group["params"]:
                state = self.state[p]
                state["step"] = torch.zeros(1)
                state["exp_avg"] = torch.zeros_like(p.data)
                state["exp_avg_sq"] = torch.zeros_like(p.data)

    def share_memory(self) -> SharedAdam:
        for group in self.param_groups:
            for p in group["params"]:
                for v in self.state[p].values():
                    v.share_memory_()
        return self

    @torch.no_grad()
    def step(self, closure=None):  # noqa: ANN001, ANN201 - torch.optim signature
        for group in self.param_groups:
            b1, b2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                grad = p.grad
                if group["weight_decay"]:
                    grad = grad.add(p, alpha=group["weight_decay"])
                st = self.state[p]
                st["step"] += 1
                st["exp_avg"].mul_(b1).add_(grad, alpha=1 - b1)
                st["exp_avg_sq"].mul_(b2).addcmul_(grad, grad, value=1 - b2)
                step = float(st["step"].item())
                denom = st["exp_avg_sq"].sqrt().add_(group["eps"])
                lr = group["lr"] * math.sqrt(1 - b2**step) / (1 - b1**step)
                p.addcdiv_(st["exp_avg"], denom, value=-lr)
        return None
