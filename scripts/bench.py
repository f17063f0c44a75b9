"""Speed benchmarks of loat_graph, one subcommand each (see docs/benchmarks.md).

    .venv/bin/python scripts/bench.py env --json /tmp/bench_env.json

A subcommand is a function ``bench_<name>(args) -> dict`` registered in ``BENCHES`` with the
function that adds its options (``ADD_ARGS``); the figures are printed and, with ``--json``,
written atomically.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.host import host_info  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402

#: Goals of the benchmark issue on a 2-core machine (for the printed comparison only).
ENV_GOALS = {
    "single_step_per_s": (">=", 20_000),
    "batched_4096_step_per_s": (">=", 200_000),
    "visibility_precompute_s": ("<=", 60.0),
    "visibility_cached_load_s": ("<=", 2.0),
}


def bench_env(args: argparse.Namespace) -> dict:
    """Environment steps/s (single and batched), scene loading, visibility precompute."""
    from loat_graph.bench.speed import bench_env as run

    return run(
        steps=args.steps,
        batch_sizes=tuple(args.batch_sizes),
        batch_iterations=args.batch_iterations,
        n_scenes=args.scenes,
    )


def _add_env_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=int, default=200_000, help="single-env steps (default 200000)")
    p.add_argument(
        "--batch-sizes",
        type=int,
        nargs="+",
        default=[256, 4096],
        help="batched env sizes N (default 256 4096)",
    )
    p.add_argument(
        "--batch-iterations", type=int, default=200, help="batch steps per size (default 200)"
    )
    p.add_argument(
        "--scenes",
        type=int,
        default=None,
        help="only the first K scenes of the scene file (default: all 120)",
    )


def bench_graphs(args: argparse.Namespace) -> dict:
    """Zone-graph construction speed: delegated to loat_graph.graph.bench.bench_graphs()."""
    try:
        module = importlib.import_module("loat_graph.graph.bench")
    except ModuleNotFoundError as exc:
        if exc.name not in ("loat_graph.graph.bench", "loat_graph.graph"):
            raise
        sys.exit(
            "bench.py graphs: loat_graph.graph.bench is not there yet (the zone-graph "
            "benchmark is written with the zone graphs); nothing to run"
        )
    return module.bench_graphs()


def bench_train(args: argparse.Namespace) -> dict:
    """Training decisions/s of the zone policy (A2C, PPO, A3C), actions/s of the low-level
    baselines (lowlevel_a2c, ...), and peak memory."""
    from loat_graph.bench.training import bench_train as run

    return run(
        seconds=args.seconds,
        algos=tuple(args.algos),
        workers=args.workers,
        affinity=args.affinity,
        n_envs=args.envs,
        lowlevel_envs=args.lowlevel_envs,
        ppo_epochs=args.ppo_epochs,
        overrides=tuple(args.set),
    )


def _add_train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, default=40.0, help="training time per run (default 40)")
    p.add_argument(
        "--algos",
        nargs="+",
        default=["a2c", "ppo", "a3c"],
        choices=["a2c", "ppo", "a3c", "lowlevel_a2c", "lowlevel_ppo", "lowlevel_a3c"],
        help="the first zone algorithm gives decisions_per_s; lowlevel_<algo> trains SAVN's "
        "low-level policy (actions_per_s_lowlevel_<algo>)",
    )
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--envs", type=int, default=256, help="episodes per A2C/PPO worker")
    p.add_argument(
        "--lowlevel-envs", type=int, default=128, help="episodes per low-level A2C/PPO worker"
    )
    p.add_argument("--affinity", default="none", choices=["none", "ea", "ga", "loat"])
    p.add_argument(
        "--ppo-epochs",
        type=int,
        default=None,
        help="PPO's passes over each rollout (default: algo=ppo's, 4; the study's zone runs: 2)",
    )
    p.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="loat-train overrides of the zone runs, composed on experiment=hoz (the study's "
        "zone settings: --set algo.epochs=2 target_prior=pose_model walk_goal=pose_model "
        "zones.n_zones=16, with --envs 128)",
    )


def bench_learner(args: argparse.Namespace) -> dict:
    """The learner's microseconds per decision (rollout forwards, update), one process and
    thread, optionally alternating with another checkout (``--compare``)."""
    from loat_graph.bench.training import bench_learner as run

    return run(
        algos=tuple(args.algos),
        n_envs=args.envs,
        rollouts=args.rollouts,
        rounds=args.rounds,
        overrides=tuple(args.set),
        compare=args.compare,
        ppo_epochs=args.ppo_epochs,
    )


def _add_learner_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algos", nargs="+", default=["a2c", "ppo"], choices=["a2c", "ppo"])
    p.add_argument("--envs", type=int, default=128, help="episodes N (default 128)")
    p.add_argument("--rollouts", type=int, default=20, help="timed rollouts (default 20)")
    p.add_argument("--rounds", type=int, default=3, help="fresh processes per tree (default 3)")
    p.add_argument(
        "--ppo-epochs", type=int, default=None, help="PPO's passes (default 4; the study's: 2)"
    )
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="loat-train overrides")
    p.add_argument(
        "--compare",
        default=None,
        metavar="DIR",
        help="root of another checkout, timed in alternation with this one",
    )


def bench_policy(args: argparse.Namespace) -> dict:
    """Inference latency per decision (batch 1, CPU) and parameter counts of the zone policy."""
    from loat_graph.bench.training import bench_policy as run

    return run(n_obs=args.observations)


def _add_policy_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--observations", type=int, default=300)


def bench_runtime(args: argparse.Namespace) -> dict:
    """Robot runtime latency: Navigator.update + next_goal per step (p50_ms, p99_ms)."""
    from loat_graph.bench.runtime import bench_runtime as run

    return run(
        checkpoint=args.checkpoint,
        episodes=args.episodes,
        detector=args.detector,
        suite=args.suite,
        split=args.split,
    )


def _add_runtime_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        help="zone-policy checkpoint (default: a released one that loads, else an "
        "untrained ZonePolicy)",
    )
    p.add_argument("--episodes", type=int, default=12, help="recorded episodes (default 12)")
    p.add_argument("--detector", default="realistic", choices=["exact", "realistic", "harsh"])
    p.add_argument("--suite", default="small")
    p.add_argument("--split", default="val", choices=["val", "test"])


def bench_walks(args: argparse.Namespace) -> dict:
    """Build time and size of the batched trainer's walk tables (cold and warm cache)."""
    from loat_graph.bench.training import bench_walk_tables

    return bench_walk_tables(args.walk_goal, args.n_zones, args.scenes)


def _add_walks_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--walk-goal", default="near", help="walk_goal (default near)")
    p.add_argument("--n-zones", type=int, default=16, help="zones per room (default 16)")
    p.add_argument("--scenes", type=int, default=None, help="first N training rooms only")


RUNTIME_GOALS = {"p99_ms": ("<=", 10.0)}

POLICY_GOALS = {
    "decisions_per_s": (">=", 10_000),
    "peak_memory_mb_a2c": ("<=", 2048),
    "latency_ms_p99_none": ("<=", 5.0),
    "latency_ms_p99_loat": ("<=", 5.0),
}

#: Subcommand name -> (benchmark, option adder).
BENCHES: dict[
    str,
    tuple[Callable[[argparse.Namespace], dict], Callable[[argparse.ArgumentParser], None] | None],
] = {
    "env": (bench_env, _add_env_args),
    "graphs": (bench_graphs, None),
    "train": (bench_train, _add_train_args),
    "learner": (bench_learner, _add_learner_args),
    "policy": (bench_policy, _add_policy_args),
    "runtime": (bench_runtime, _add_runtime_args),
    "walks": (bench_walks, _add_walks_args),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="bench", required=True)
    for name, (fn, add_args) in BENCHES.items():
        p = sub.add_parser(name, help=(fn.__doc__ or "").splitlines()[0])
        p.add_argument("--json", type=Path, default=None, help="write the figures to this file")
        if add_args is not None:
            add_args(p)
    return parser


def _print(figures: dict, goals: dict) -> None:
    for key, value in figures.items():
        text = f"{value:,.3f}" if isinstance(value, float) else str(value)
        goal = goals.get(key)
        if goal is not None:
            op, target = goal
            met = value >= target if op == ">=" else value <= target
            text += f"   (goal {op} {target:,}: {'met' if met else 'MISSED'})"
        print(f"{key:32s} {text}")


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    fn, _ = BENCHES[args.bench]
    # Other processes on a shared machine slow every timing: record how busy it was.
    load_before = os.getloadavg()[0]
    figures = fn(args)
    command = " ".join(["scripts/bench.py", *(argv if argv is not None else sys.argv[1:])])
    figures = {
        "bench": args.bench,
        "command": command,
        **host_info(),
        "load_average_1min_before": load_before,
        "load_average_1min_after": os.getloadavg()[0],
        **figures,
    }
    _print(
        figures, {**ENV_GOALS, **POLICY_GOALS, **(RUNTIME_GOALS if args.bench == "runtime" else {})}
    )
    if args.json is not None:
        atomic_write_json(args.json, figures)
        print(f"wrote {args.json}")
    return figures


if __name__ == "__main__":
    main()
