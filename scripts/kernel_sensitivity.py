"""How much a training run depends on the CPU kernels torch picks (docs/training.md, "Numerics:
why a seed can train differently on another machine").

Trains one seed of each experiment once per kernel choice, each in a fresh process whose
environment pins the choice (MKL's code branch ``MKL_CBWR``, ATen's ``ATEN_CPU_CAPABILITY``),
with the study's zone settings, and prints per run: the kernels it had (from its summary's
``host``), its numerics fingerprint, its best val SPL and the largest weight difference from the
experiment's first choice (``native``).

    .venv/bin/python scripts/kernel_sensitivity.py --decisions 20000 --val-episodes 50 \\
        --json /tmp/kernels_20k.json
    .venv/bin/python scripts/kernel_sensitivity.py --decisions 251904 --eval-every 250000 \\
        --val-episodes 1000 --json /tmp/kernels_250k.json   # the study's first validation
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.host import host_info  # noqa: E402
from loat_graph.io import atomic_write_json, read_json  # noqa: E402
from loat_graph.numerics import PORTABLE_ENV  # noqa: E402
from loat_graph.paths import REPO_ROOT  # noqa: E402

#: Each kernel choice and the environment that makes it (``native``: none of these set).
CHOICES = {
    "native": {},
    "mkl_auto": {"MKL_CBWR": "AUTO"},  # this CPU's branch, fixed cache sizes and reductions
    "mkl_compatible": {"MKL_CBWR": "COMPATIBLE"},
    "aten_default": {"ATEN_CPU_CAPABILITY": "default"},
    "portable": dict(PORTABLE_ENV),  # = numerics=portable
}
#: The study's zone settings (scripts/study.py ZONE_SETTINGS) and validation suites.
STUDY_SET = [
    "suite=study",
    "val_suites=[hoz22,small]",
    "algo=ppo",
    "algo.epochs=2",
    "target_prior=pose_model",
    "walk_goal=pose_model",
    "zones.n_zones=16",
    "model.target_blind=true",
]


def train(experiment: str, choice: str, args: argparse.Namespace) -> Path:
    out = args.root / f"{experiment}-{choice}"
    overrides = [
        f"experiment={experiment}",
        f"name={experiment}",
        f"seed={args.seed}",
        f"out_dir={out}",
        f"algo.total_decisions={args.decisions}",
        f"eval_every={args.eval_every or args.decisions}",
        f"checkpoint_every={args.eval_every or args.decisions}",
        f"val_episodes={args.val_episodes}",
        "progress=false",
        *STUDY_SET,
    ]
    env = {k: v for k, v in os.environ.items() if k not in PORTABLE_ENV}
    p = subprocess.run(
        [sys.executable, "-m", "loat_graph.cli.train", *overrides],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        env={**env, **CHOICES[choice]},
    )
    if p.returncode != 0:
        raise SystemExit(f"kernel_sensitivity: {experiment} ({choice}) failed:\n{p.stderr[-3000:]}")
    return out


def max_weight_difference(a: Path, b: Path) -> tuple[float, str]:
    """The largest absolute difference between two runs' final weights, and its tensor."""
    wa = torch.load(a / "last.pt", weights_only=True)["model"]
    wb = torch.load(b / "last.pt", weights_only=True)["model"]
    return max(((wa[k] - wb[k]).abs().max().item(), k) for k in wa)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--experiments", nargs="+", default=["hoz", "hoz_ea"])
    ap.add_argument("--choices", nargs="+", default=list(CHOICES), choices=list(CHOICES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--decisions", type=int, default=20_000)
    ap.add_argument("--eval-every", type=int, default=None, help="default: --decisions")
    ap.add_argument("--val-episodes", type=int, default=50)
    ap.add_argument("--root", type=Path, default=REPO_ROOT / "runs" / "kernel_sensitivity")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.choices[0] != "native":
        ap.error("--choices: the first is the reference the others are compared with: native")
    rows = []
    for experiment in args.experiments:
        ref = None
        for choice in args.choices:
            out = train(experiment, choice, args)
            summary = read_json(out / "summary.json")
            host = summary["host"]
            diff, tensor = (0.0, "") if ref is None else max_weight_difference(ref, out)
            ref = ref or out
            rows.append(
                {
                    "experiment": experiment,
                    "choice": choice,
                    "mkl_branch": host.get("mkl_branch"),
                    "cpu_capability": host["cpu_capability"],
                    "fingerprint": host.get("numerics_fingerprint"),
                    "best_val_spl": summary["best_val_spl"],
                    "max_weight_diff": diff,
                    "tensor": tensor,
                }
            )
            r = rows[-1]
            print(
                f"{experiment:8s} {choice:15s} MKL {r['mkl_branch']:10s} ATen "
                f"{r['cpu_capability']:8s} {r['fingerprint']}  val SPL {r['best_val_spl']:.6f}  "
                f"max |w - w_native| {diff:.3g} {tensor}",
                flush=True,
            )
    doc = {
        "command": " ".join(["scripts/kernel_sensitivity.py", *(argv or sys.argv[1:])]),
        "decisions": args.decisions,
        "seed": args.seed,
        "host": host_info(),  # the machine; each run's own kernels are in its row
        "runs": rows,
    }
    if args.json:
        atomic_write_json(args.json, doc)
    return doc


if __name__ == "__main__":
    main()
