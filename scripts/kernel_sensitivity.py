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
    .venv/bin/python scripts/kernel_sensitivity.py --ops --choices native mkl_auto \\
        --json /tmp/kernels_ops.json   # which operations round differently, in order

``--ops`` logs one rollout and one update (1,024 decisions, one worker) through torch's
dispatcher and compares each operation's result with the native run's.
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
from loat_graph.study.methods import ZONE_SETTINGS  # noqa: E402

#: Each kernel choice and the environment that makes it (``native``: none of these set).
CHOICES = {
    "native": {},
    "mkl_auto": {"MKL_CBWR": "AUTO"},  # this CPU's branch, fixed cache sizes and reductions
    "mkl_compatible": {"MKL_CBWR": "COMPATIBLE"},
    "aten_default": {"ATEN_CPU_CAPABILITY": "default"},
    "portable": dict(PORTABLE_ENV),  # = numerics=portable
}
#: The study's suites and zone-policy settings (loat_graph.study.methods.ZONE_SETTINGS).
STUDY_SET = ["suite=study", "val_suites=[hoz22,small]", "algo=ppo", *ZONE_SETTINGS]


def pinned_env(choice: str) -> dict[str, str]:
    """This process's environment with ``choice``'s pins instead of any it had."""
    env = {k: v for k, v in os.environ.items() if k not in PORTABLE_ENV}
    return {**env, **CHOICES[choice]}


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
    p = subprocess.run(
        [sys.executable, "-m", "loat_graph.cli.train", *overrides],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        env=pinned_env(choice),
    )
    if p.returncode != 0:
        raise SystemExit(f"kernel_sensitivity: {experiment} ({choice}) failed:\n{p.stderr[-3000:]}")
    return out


def trace(experiment: str, seed: int, out: Path) -> None:
    """One rollout and one update of ``experiment`` at the study's zone settings, one worker, in
    this process: each tensor operation's name, input shapes and a hash of its floating-point
    outputs, in order, written to ``out`` (run by :func:`first_differences` in a pinned
    process)."""
    import hashlib

    from hydra import compose, initialize_config_module
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils._pytree import tree_flatten

    import loat_graph.a3c.sync as sync
    from loat_graph.a3c.trainer import train as train_run
    from loat_graph.cli.train import run_config

    log: list[list] = []

    class Log(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # noqa: ANN001, ANN204
            result = func(*args, **(kwargs or {}))
            floats = [
                t
                for t in tree_flatten(result)[0]
                if isinstance(t, torch.Tensor) and t.dtype.is_floating_point and t.numel()
            ]
            if floats:
                h = hashlib.md5()
                for t in floats:
                    h.update(t.detach().contiguous().numpy().tobytes())
                shapes = [
                    list(a.shape) for a in tree_flatten(args)[0] if isinstance(a, torch.Tensor)
                ]
                log.append([str(func), shapes, h.hexdigest()])
            return result

    def logged(method):  # noqa: ANN001, ANN202
        def run(self, *a):  # noqa: ANN001, ANN202
            with Log():
                return method(self, *a)

        return run

    sync.SyncTrainer.rollout = logged(sync.SyncTrainer.rollout)
    sync.SyncTrainer.update = logged(sync.SyncTrainer.update)
    overrides = [f"experiment={experiment}", f"name={experiment}", f"seed={seed}"]
    overrides += [f"out_dir={out.with_suffix('')}", "algo.workers=1", "algo.total_decisions=1024"]
    overrides += ["eval_every=100000", "checkpoint_every=100000", "val_episodes=8"]
    overrides += ["progress=false", *STUDY_SET]
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    train_run(run_config(cfg))
    atomic_write_json(out, log)


def first_differences(experiment: str, args: argparse.Namespace) -> list[dict]:
    """Per kernel choice: how many of one rollout and update's operations give other results
    than under ``native``, and the first of them."""
    logs = {}
    for choice in args.choices:
        out = args.root / f"trace-{experiment}-{choice}.json"
        p = subprocess.run(
            [sys.executable, __file__, "--trace", experiment, str(out), f"--seed={args.seed}"],
            capture_output=True,
            text=True,
            cwd=REPO_ROOT,
            env=pinned_env(choice),
        )
        if p.returncode != 0:
            raise SystemExit(
                f"kernel_sensitivity: trace {experiment} ({choice}):\n{p.stderr[-3000:]}"
            )
        logs[choice] = read_json(out)
    rows, ref = [], logs[args.choices[0]]
    for choice in args.choices[1:]:
        ops = logs[choice]
        if [o[:2] for o in ops] != [o[:2] for o in ref]:
            raise SystemExit(f"kernel_sensitivity: {experiment} ({choice}) ran other operations")
        differ = [i for i, (a, b) in enumerate(zip(ref, ops, strict=True)) if a[2] != b[2]]
        first = ref[differ[0]] if differ else None
        rows.append(
            {
                "experiment": experiment,
                "choice": choice,
                "operations": len(ops),
                "differing": len(differ),
                "first": None if first is None else {"op": first[0], "inputs": first[1]},
            }
        )
        r = rows[-1]
        print(
            f"{experiment:8s} {choice:15s} {r['differing']:6d} of {r['operations']} operations "
            f"differ; first: {r['first']}",
            flush=True,
        )
    return rows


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
    ap.add_argument(
        "--ops",
        action="store_true",
        help="instead of training: one rollout and update per choice (one worker), compared "
        "operation by operation with native's (how many results differ, the first of them)",
    )
    ap.add_argument("--trace", nargs=2, metavar=("EXPERIMENT", "FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.trace:  # the pinned child process of --ops
        trace(args.trace[0], args.seed, Path(args.trace[1]))
        return {}
    if args.choices[0] != "native":
        ap.error("--choices: the first is the reference the others are compared with: native")
    rows = []
    if args.ops:
        args.root.mkdir(parents=True, exist_ok=True)
        rows = [r for e in args.experiments for r in first_differences(e, args)]
    for experiment in args.experiments if not args.ops else []:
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
