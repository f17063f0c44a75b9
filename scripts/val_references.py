#!/usr/bin/env python
"""The references a learned policy must beat, on the validation episodes the trainer selects
with (the study's: ``val_episodes`` spread over the ``hoz22`` and ``small`` val lists): the
untrained policy of each seed, every training-free rule, the supervised potential agents and the
privileged oracle. Writes JSON that ``scripts/plot_curves.py`` draws as lines.

    python scripts/val_references.py --out docs/val_references.json --val-episodes 1000

``--zones n_zones=16`` measures them all on other zone graphs (``ZoneSettings`` fields, the
trainer's ``zones.*`` and the agents' ``agent.settings.*``). ``--target-prior pose_model`` and
``--policy rule_prior=1.0`` (``PolicyConfig`` fields, the trainer's ``model.*``) build the
untrained policies as a run with those settings would. ``--walk-goal pose_model`` ends every
agent's walks to zones at the pose model's best pose of the zone (the run setting
``walk_goal``, ``loat-eval walk_goal=``), the untrained policies' and the rules' alike.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
import yaml  # noqa: E402

from loat_graph.a3c.config import RunConfig  # noqa: E402
from loat_graph.a3c.trainer import evaluate_policy, setup, validation_episodes  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.graph import ZoneSettings  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import summarize  # noqa: E402
from loat_graph.policy.build import PolicyConfig  # noqa: E402
from loat_graph.study.methods import ZONE_RULES, training_free_agent  # noqa: E402

RULES = (*ZONE_RULES, "oracle_zone")


def settings(pairs: list[str]) -> dict:
    """KEY=VALUE strings as a dict of YAML-read values."""
    return {k: yaml.safe_load(v) for k, v in (z.split("=", 1) for z in pairs)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--val-episodes", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--affinities", nargs="*", default=["none", "ea", "ga", "loat"])
    ap.add_argument("--rules", nargs="+", default=list(RULES))
    ap.add_argument(
        "--zones", nargs="*", default=[], help="ZoneSettings KEY=VALUE, e.g. n_zones=16"
    )
    ap.add_argument("--target-prior", default="room", help="the run's target_prior")
    ap.add_argument("--policy", nargs="*", default=[], help="PolicyConfig KEY=VALUE")
    ap.add_argument("--walk-goal", default="anchor", help="the run's walk_goal")
    args = ap.parse_args(argv)
    zones = ZoneSettings(**settings(args.zones))
    policy = settings(args.policy)
    out: dict = {
        "val_episodes": args.val_episodes,
        "zones": args.zones,
        "target_prior": args.target_prior,
        **({"walk_goal": args.walk_goal} if args.walk_goal != "anchor" else {}),
        "policy": args.policy,
        "untrained": {},
        "rules": {},
    }

    def run_config(aff: str = "none", seed: int = 0) -> RunConfig:
        return RunConfig(
            seed=seed,
            suite="study",
            val_suites=("hoz22", "small"),
            val_episodes=args.val_episodes,
            policy=PolicyConfig(affinity=aff, **policy),
            graph=zones,
            target_prior=args.target_prior,
            walk_goal=args.walk_goal,
        )

    for aff in args.affinities:
        for seed in args.seeds:
            torch.manual_seed(seed)
            s = setup(run_config(aff, seed))
            res = evaluate_policy(s.method, s.model, s.val_episodes)
            out["untrained"].setdefault(aff, {})[str(seed)] = {
                k: res[k] for k in ("sr", "spl", "sr_long", "spl_long")
            }
            print(f"untrained {aff} seed {seed}: SPL {res['spl']:.3f}", flush=True)
    episodes = validation_episodes(run_config())
    for name in args.rules:
        t0 = time.time()
        res = summarize(
            run_episodes(
                training_free_agent(name, args.zones, args.walk_goal), episodes, progress=False
            ),
            n_boot=0,
        )
        out["rules"][name] = {k: res[k] for k in ("sr", "spl", "sr_long", "spl_long")}
        print(f"{name}: SPL {res['spl']:.3f} ({time.time() - t0:.0f} s)", flush=True)
    atomic_write_json(args.out, out)
    print(json.dumps(out["rules"], indent=1))


if __name__ == "__main__":
    main()
