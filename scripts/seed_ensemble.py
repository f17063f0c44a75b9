#!/usr/bin/env python
"""Val SPL of zone policies alone and as one ensemble: each decision takes the argmax of the
members' mean log-probabilities over the choosable zones, every member stepping its own LSTM
state (a val-only check of whether combining seeds adds what one seed lacks; docs/training.md,
"Seed ensembles, and the policy times the rule"). ``--rule-weight B`` adds B times the rule's log-score (``rule_logits``, the
score ``agent=potential_searched`` takes the argmax of) to that mean, a product of the learned
policies and the rule, each B a row of its own (``--rule-weight 0 0.3 1 3``).

    .venv/bin/python scripts/seed_ensemble.py runs/hoz/seed0/hoz/best.pt \\
        runs/hoz/seed1/hoz/best.pt runs/hoz/seed2/hoz/best.pt --json /tmp/ens.json

The members are checkpoints (``best.pt``) of one method trained with the same settings but the
seed; they are evaluated greedily, batched (``evaluate_vec``), on the val episodes the first
member's run validated on (its ``val_suites`` and ``val_episodes``), with that run's zone graphs,
target prior, walk goals and detector. Nothing here reads test episodes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.a3c.method import load_model  # noqa: E402
from loat_graph.a3c.trainer import evaluate_policy, setup  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.policy.model import PolicyOutput, ZoneBatch, ZonePolicy, rule_logits  # noqa: E402

#: The figures kept per agent.
KEYS = ("sr", "spl", "sr_long", "spl_long")


class Ensemble(torch.nn.Module):
    """Zone policies of one hidden size acting as one: the LSTM state is the members' states
    joined, (B, M H) each of h and c, so a caller that zeros a row resets every member."""

    def __init__(self, members: list[ZonePolicy], rule_weight: float = 0.0) -> None:
        super().__init__()
        sizes = {m.hidden_dim for m in members}
        if not members or len(sizes) != 1:
            raise ValueError(f"an ensemble needs members of one hidden size, got {sorted(sizes)}")
        self.members = torch.nn.ModuleList(members)
        self.hidden_dim = sizes.pop()
        self.rule_weight = rule_weight

    def initial_hidden(self, batch: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
        hs = [m.initial_hidden(batch) for m in self.members]
        return torch.cat([h for h, _ in hs], -1), torch.cat([c for _, c in hs], -1)

    @torch.no_grad()
    def act(
        self,
        obs: ZoneBatch,
        hidden: tuple[torch.Tensor, torch.Tensor],
        deterministic: bool = True,
        generator: torch.Generator | None = None,
    ) -> PolicyOutput:
        """The argmax of the members' mean log-probabilities (B,), plus ``rule_weight`` times
        the rule's log-score over the same choosable zones; greedy only."""
        if not deterministic:
            raise ValueError("the ensemble acts greedily only")
        h = self.hidden_dim
        outs = [
            m.act(obs, (hidden[0][:, i * h : (i + 1) * h], hidden[1][:, i * h : (i + 1) * h]), True)
            for i, m in enumerate(self.members)
        ]
        log_p = torch.stack([torch.log_softmax(o.logits, -1) for o in outs]).mean(0)  # (B, K)
        if self.rule_weight:  # -inf (not choosable) stays -inf
            log_p = log_p + self.rule_weight * rule_logits(obs)
        action = log_p.argmax(-1)

        def mean(field: str) -> torch.Tensor:
            return torch.stack([getattr(o, field) for o in outs]).mean(0)

        value = mean("value")
        return PolicyOutput(
            action,
            log_p.gather(-1, action[:, None]).squeeze(-1),
            torch.zeros_like(value),
            value,
            (
                torch.cat([o.hidden[0] for o in outs], -1),
                torch.cat([o.hidden[1] for o in outs], -1),
            ),
            mean("gamma"),
            mean("affinity"),
            log_p,
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("checkpoints", nargs="+", type=Path, help="the members' best.pt files")
    ap.add_argument("--val-episodes", type=int, help="override the first run's val_episodes")
    ap.add_argument(
        "--rule-weight", type=float, nargs="+", default=[0.0], help="the rule's weights, a row each"
    )
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    loaded = []
    for path in args.checkpoints:
        try:
            loaded.append(load_model(path))
        except (FileNotFoundError, ValueError) as exc:
            raise SystemExit(f"seed_ensemble: {exc}") from None
    methods = {c.method for c, _ in loaded}
    if len(methods) != 1:
        raise SystemExit(f"seed_ensemble: the members are of several methods {sorted(methods)}")
    cfg = loaded[0][0]
    if args.val_episodes is not None:
        cfg = dataclasses.replace(cfg, val_episodes=args.val_episodes)
    models = [m.eval() for _, m in loaded]
    if not isinstance(models[0], ZonePolicy):
        raise SystemExit(f"seed_ensemble: {cfg.method!r} is not a zone policy method")
    s = setup(cfg)
    out: dict = {"val_episodes": len(s.val_episodes), "members": {}}
    for path, model in zip(args.checkpoints, models, strict=True):
        res = evaluate_policy(s.method, model, s.val_episodes)
        out["members"][str(path)] = {k: res[k] for k in KEYS}
        print(f"{path}: val SPL {res['spl']:.4f}", flush=True)
    spls = [m["spl"] for m in out["members"].values()]
    out["members_mean_spl"] = sum(spls) / len(spls)
    for w in args.rule_weight:
        res = evaluate_policy(s.method, Ensemble(models, w).eval(), s.val_episodes)
        out["ensemble" if w == 0 else f"ensemble_rule_{w:g}"] = {k: res[k] for k in KEYS}
        print(
            f"ensemble of {len(models)}, rule weight {w:g}: val SPL {res['spl']:.4f} "
            f"(members' mean {out['members_mean_spl']:.4f}, best {max(spls):.4f})"
        )
    if args.json:
        atomic_write_json(args.json, out)
    else:
        print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
