#!/usr/bin/env python
"""The study: train every learned method with several seeds, select checkpoints on val,
evaluate on test, and write docs/results.md and docs/results.json.

Zone policies (HOZ, E.A., G.A., LOAT) get the same algorithm and hyper-parameters (``--algo``
and ``--zone-set``, chosen on val: docs/training.md) and the same budget in decisions (``--decisions``; LOAT's two
stages share it 3/4 and 1/4); the low-level baselines (SAVN, HOZ's low-level design) get a
budget in actions (``--lowlevel-actions``) with the batched trainer (``--lowlevel-algo``, PPO
by default: A2C collapses, docs/training.md), validated every ``--lowlevel-eval-every`` actions; ``--lowlevel-minutes``
optionally caps their wall time as well. Their budget is reported next to their rows.

    scripts/study.sh                       # the whole study (see docs/results.md for its time)
    python scripts/study.py --decisions 2000000 --seeds 0 1 2
    python scripts/study.py --report-only  # re-aggregate finished runs

Runs that finished (summary.json present) are not trained again, and a run that was stopped
continues from its last.pt (resume=true), so a stopped study resumes losing at most one
checkpoint interval.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.a3c.method import load_agent  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.host import host_info  # noqa: E402
from loat_graph.io import atomic_write, atomic_write_json, read_json  # noqa: E402
from loat_graph.metrics import EpisodeResult, results_to_json  # noqa: E402
from loat_graph.numerics import NUMERICS, restart_pinned, use_numerics  # noqa: E402
from loat_graph.paths import REPO_ROOT, data_dir  # noqa: E402
from loat_graph.policy.checkpoint import read_checkpoint  # noqa: E402
from loat_graph.study.aggregate import paired_seed_difference, summarize_seeds  # noqa: E402
from loat_graph.study.methods import LOW_LEVEL, ZONE_SETTINGS, training_free_agent  # noqa: E402
from loat_graph.study.report import write_report  # noqa: E402

#: Learned methods: (experiment, share of the budget) per stage.
LEARNED = {
    "savn": [("savn", 1.0)],
    "hoz_lowlevel": [("hoz_lowlevel", 1.0)],
    "hoz": [("hoz", 1.0)],
    "hoz_ea": [("hoz_ea", 1.0)],
    "hoz_ga": [("hoz_ga", 1.0)],
    "loat": [("loat_stage1", 0.75), ("loat_stage2", 0.25)],
}
# LOW_LEVEL (loat_graph.study.methods): budget and eval_every in actions (--lowlevel-*)
#: Default actions per low-level run and seed (PPO: about 4 minutes on this 2-core machine).
LOWLEVEL_ACTIONS = 1_000_000
#: Training-free agents (conf/agent) and whether they are random (evaluated once per seed).
TRAINING_FREE = {
    "random": True,
    "random_zone": True,
    "nearest_unvisited": False,
    "llm_greedy": False,
    "llm_greedy_weighted": False,
    "potential": False,
    "potential_lookahead": False,
    "potential_pose": False,
    "potential_searched": False,
    "oracle_zone": False,
    "oracle": False,
}
#: The non-privileged rules every learned zone policy is compared with (paired differences).
RULES = (
    "llm_greedy_weighted",
    "potential",
    "potential_lookahead",
    "potential_pose",
    "potential_searched",
)
SUITES = ("hoz22", "small")


def run_arguments(
    method: str,
    experiment: str,
    share: float,
    seed: int,
    args: argparse.Namespace,
    out: Path,
    previous: Path | None,
) -> tuple[list[str], str]:
    """The ``loat-train`` overrides of one stage of one seed, and its budget in words. Zone
    policies get ``--algo`` and the ``--zone-set`` settings (the same for all four)."""
    run_args = [
        f"experiment={experiment}",
        f"seed={seed}",
        f"out_dir={out}",
        "suite=study",
        "val_suites=[hoz22,small]",
        f"val_episodes={args.val_episodes}",
        "progress=false",
        "resume=true",  # a stopped study continues its runs from last.pt
        f"name={method}",
        f"numerics={args.numerics}",
    ]
    if previous is not None:
        run_args.append(f"init_checkpoint={previous / 'best.pt'}")
    if method in LOW_LEVEL:
        actions = int(args.lowlevel_actions * share)
        budget = f"{actions:,} actions, algo={args.lowlevel_algo}"
        run_args += [
            f"algo={args.lowlevel_algo}",
            f"algo.total_decisions={actions}",
            f"eval_every={args.lowlevel_eval_every}",
            f"checkpoint_every={args.lowlevel_eval_every}",
        ]
        if args.lowlevel_minutes is not None:
            budget += f", at most {args.lowlevel_minutes * share:.2f} min"
            run_args.append(f"algo.max_minutes={args.lowlevel_minutes * share}")
    else:
        budget = f"{int(args.decisions * share):,} decisions"
        run_args += [
            f"algo={args.algo}",
            f"algo.total_decisions={int(args.decisions * share)}",
            f"eval_every={args.eval_every}",
            f"checkpoint_every={args.eval_every}",
            *args.zone_set,
        ]
    return run_args, budget


def train_method(method: str, seed: int, args: argparse.Namespace, root: Path) -> Path:
    """Train (or find) one seed of a method; returns the run folder of its final stage."""
    previous = None
    for experiment, share in LEARNED[method]:
        out = root / method / f"seed{seed}" / experiment
        if not (out / "summary.json").exists():
            run_args, budget = run_arguments(method, experiment, share, seed, args, out, previous)
            print(f"[study] train {method} seed {seed} ({experiment}, {budget})", flush=True)
            p = subprocess.run(
                [sys.executable, "-m", "loat_graph.cli.train", *run_args],
                capture_output=True,
                text=True,
            )
            (out / "train.log").write_text(p.stdout + p.stderr) if out.exists() else None
            if p.returncode != 0:
                raise RuntimeError(f"training {method} seed {seed} failed:\n{p.stderr[-3000:]}")
        previous = out
    return previous


def method_seeds(method: str, args: argparse.Namespace) -> list[int]:
    """The seeds a method is trained and evaluated on: ``--lowlevel-seeds`` for the low-level
    baselines (when given), ``--seeds`` for the others."""
    return args.lowlevel_seeds if method in LOW_LEVEL and args.lowlevel_seeds else args.seeds


def stage_summaries(method: str, run: Path) -> list[dict]:
    """The summary.json of each of a method's stages (``LEARNED``), ``run`` its last stage's
    folder (as ``train_method`` returns it)."""
    return [
        read_json(run.parent / experiment / "summary.json") for experiment, _ in LEARNED[method]
    ]


def train_only(args: argparse.Namespace) -> dict:
    """``--train-only``: train (or find) every method's seeds and write, per method and seed,
    each stage's decisions and ``train_seconds`` (from its summary.json) and their sums."""
    # the package the training processes import (``python -m`` from this working directory)
    which = [sys.executable, "-c", "import loat_graph; print(loat_graph.__file__)"]
    package = subprocess.run(which, capture_output=True, text=True, check=True).stdout.strip()
    doc: dict = {
        "command": " ".join(sys.argv),
        "package": str(Path(package).resolve().parent),
        "zone_set": list(args.zone_set),
        "host": host_info(),
        "runs": {},
    }
    for method in args.methods:
        for seed in method_seeds(method, args):
            stages = stage_summaries(method, train_method(method, seed, args, args.root))
            rec = {
                "stages": [
                    {k: s.get(k) for k in ("name", "decisions", "train_seconds", "best_val_spl")}
                    for s in stages
                ],
                "decisions": sum(s["decisions"] for s in stages),
                "train_seconds": sum(s["train_seconds"] for s in stages),
            }
            doc["runs"].setdefault(method, {})[f"seed{seed}"] = rec
            print(
                f"[study] {method} seed {seed}: {rec['decisions']:,} decisions in "
                f"{rec['train_seconds']:.1f} s of training",
                flush=True,
            )
            atomic_write_json(args.train_only, doc)
    return doc


def _results(doc: dict) -> list[EpisodeResult]:
    return [EpisodeResult(**e) for e in doc["episodes"]]


def evaluate_agent(
    make_agent, name: str, suite: str, out: Path, seed: int = 0, split: str = "test"
) -> list:
    """The outcomes of ``make_agent()`` on ``suite``'s committed ``split`` episodes, kept as
    ``out/<split>_<suite>.json`` and read from there when it exists."""
    path = out / f"{split}_{suite}.json"
    if path.exists():
        return _results(read_json(path))
    episodes = load_episodes(suite_episode_file(suite, split))
    t0 = time.time()
    results = run_episodes(make_agent(), episodes, seed=seed, progress=False)
    atomic_write_json(
        path,
        {
            "method": name,
            "suite": suite,
            "split": split,
            "seed": seed,
            "seconds": time.time() - t0,
            "episodes": results_to_json(results),
        },
    )
    print(f"[study] eval {name} on {suite}: {time.time() - t0:.0f} s", flush=True)
    return results


def zone_setting(zone_set: list[str], key: str, default: str) -> str:
    """The value of ``key`` among the ``--zone-set`` KEY=VALUE settings (``default`` if absent)."""
    values = [kv.split("=", 1)[1] for kv in zone_set if kv.split("=", 1)[0] == key]
    return values[-1] if values else default


def rule_zone_settings(zone_set: list[str]) -> list[str]:
    """The ``zones.KEY=VALUE`` settings among ``--zone-set`` as ``KEY=VALUE`` (``ZoneSettings``
    fields): the zone graphs the training-free zone agents are built on, the policies' own."""
    return [kv.removeprefix("zones.") for kv in zone_set if kv.startswith("zones.")]


def rule_folder(name: str, walk_goal: str, zones: list[str]) -> str:
    """A training-free agent's folder under ``root/training_free``: its name, and its settings
    when they differ from the defaults (so results of other settings are never reused)."""
    extra = ([f"walk_goal={walk_goal}"] if walk_goal != "anchor" else []) + [
        f"zones.{z}" for z in zones
    ]
    return name if not extra else f"{name}@{'+'.join(extra)}"


def reference_mismatch(refs: dict, zone_set: list[str]) -> str | None:
    """Why ``docs/val_references.json``'s settings are not the study's (None when they are):
    its zones, target prior, walk goal and policy settings against ``--zone-set``'s."""
    policy = [kv.removeprefix("model.") for kv in zone_set if kv.startswith("model.")]
    want = {
        "zones": sorted(rule_zone_settings(zone_set)),
        "target_prior": zone_setting(zone_set, "target_prior", "room"),
        "walk_goal": zone_setting(zone_set, "walk_goal", "anchor"),
        "policy": sorted(policy),
    }
    have = {
        "zones": sorted(refs.get("zones", [])),
        "target_prior": refs.get("target_prior", "room"),
        "walk_goal": refs.get("walk_goal", "anchor"),
        "policy": sorted(refs.get("policy", [])),
    }
    bad = [f"{k}: {have[k]} (the study's: {want[k]})" for k in want if have[k] != want[k]]
    return "; ".join(bad) or None


def release(method: str, run: Path, dest: Path, results: dict[str, list]) -> dict:
    """The best seed's checkpoint without its optimizer state (small), for loat-eval, and its
    per-episode test outcomes (``<method>.results.json``), which tests/test_released.py checks
    the checkpoint still reproduces."""
    doc = read_checkpoint(run / "best.pt")
    doc["optimizer"] = None
    doc["history"] = doc.get("history", [])[-50:]
    path = dest / f"{method}.pt"
    atomic_write(path, lambda tmp: torch.save(doc, tmp))
    atomic_write_json(
        dest / f"{method}.results.json",
        {
            suite: {
                "ids": [r.id for r in res],
                "success": [int(r.success) for r in res],
                "steps": [r.steps for r in res],
            }
            for suite, res in results.items()
        },
        indent=None,
    )
    rel = path.relative_to(REPO_ROOT) if path.is_relative_to(REPO_ROOT) else path
    return {"file": str(rel), "bytes": path.stat().st_size}


def references(args: argparse.Namespace) -> dict | None:
    """``docs/val_references.json`` when its settings are the study's (the curves' lines must
    come from the same zone graphs, target prior, walk goals and policy settings); else a
    warning that says how to measure them, and None (the report then says they are missing)."""
    path = args.docs / "val_references.json"
    if not path.exists():
        return None
    refs = read_json(path)
    why = reference_mismatch(refs, args.zone_set)
    if why is None:
        return refs
    print(
        f"[study] warning: {path} was measured with other settings ({why}); the report leaves "
        "it out. Measure it with scripts/val_references.py --out docs/val_references.json "
        "and the study's --zones, --target-prior, --walk-goal and --policy settings",
        file=sys.stderr,
        flush=True,
    )
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--decisions",
        type=int,
        default=2_000_000,
        help="training decisions per zone method and seed",
    )
    ap.add_argument("--algo", default="ppo", help="algorithm of the zone policies (conf/algo)")
    ap.add_argument(
        "--zone-set",
        nargs="*",
        default=list(ZONE_SETTINGS),
        metavar="KEY=VALUE",
        help="more loat-train settings of the zone policies' runs, the same for all four "
        f"(default: {' '.join(ZONE_SETTINGS)}, chosen on val: docs/training.md; none: plain "
        "--zone-set); walk_goal=VALUE and zones.KEY=VALUE apply to the training-free zone "
        "agents too (they walk alike and read the same zone graphs)",
    )
    ap.add_argument("--eval-every", type=int, default=250_000, help="decisions between validations")
    ap.add_argument("--val-episodes", type=int, default=1000)
    ap.add_argument(
        "--lowlevel-actions",
        type=int,
        default=LOWLEVEL_ACTIONS,
        help="training actions per low-level baseline and seed",
    )
    ap.add_argument(
        "--lowlevel-algo", default="ppo", help="algorithm of the low-level baselines (conf/algo)"
    )
    ap.add_argument(
        "--lowlevel-eval-every",
        type=int,
        default=250_000,
        help="actions between validations of the low-level baselines",
    )
    ap.add_argument(
        "--lowlevel-minutes",
        type=float,
        default=None,
        help="also stop a low-level run after this wall time (default: the action budget only)",
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument(
        "--lowlevel-seeds",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        help="seeds of the low-level baselines (the study's: 0 1 2)",
    )
    ap.add_argument("--methods", nargs="+", default=list(LEARNED))
    ap.add_argument("--root", type=Path, default=REPO_ROOT / "runs" / "study")
    ap.add_argument("--docs", type=Path, default=REPO_ROOT / "docs")
    ap.add_argument("--release", type=Path, default=data_dir() / "checkpoints")
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument(
        "--train-only",
        type=Path,
        default=None,
        metavar="JSON",
        help="only train the methods' seeds (runs already in --root are kept), print each run's "
        "training seconds (worker wall time, validations included) and write them to JSON: the "
        "study's own runs timed, without evaluating or reporting",
    )
    ap.add_argument(
        "--numerics",
        choices=NUMERICS,
        default="native",
        help="the CPU kernels of every run and evaluation (loat_graph.numerics; default native, "
        "as the committed study; portable: kernels MKL documents to agree across x86-64 CPUs, "
        "about 0.6 times the speed)",
    )
    args = ap.parse_args()
    restart_pinned(args.numerics)  # portable: torch must read the pins from the process's start
    use_numerics(args.numerics)
    bad = [kv for kv in args.zone_set if "=" not in kv or kv.startswith("=")]
    if bad:
        ap.error(f"--zone-set {bad[0]!r}: expected KEY=VALUE (a loat-train setting)")
    references(args)  # its warning before anything trains
    t_start = time.time()
    results: dict[str, dict[str, list]] = {}
    runs: dict[str, list[Path]] = {}
    seeds_of = {m: method_seeds(m, args) for m in args.methods}
    if args.train_only is not None:
        train_only(args)
        return
    for method in args.methods:
        runs[method] = []
        for seed in seeds_of[method]:
            run = (
                (args.root / method / f"seed{seed}" / LEARNED[method][-1][0])
                if args.report_only
                else train_method(method, seed, args, args.root)
            )
            runs[method].append(run)
            for suite in SUITES:
                res = evaluate_agent(
                    lambda run=run: load_agent(run / "best.pt"), method, suite, run
                )
                results.setdefault(method, {}).setdefault(suite, []).append(res)
    # the rules read the zone policies' graphs and walk where they do (``--zone-set
    # zones.*=... walk_goal=...``), kept apart on disk
    walk = zone_setting(args.zone_set, "walk_goal", "anchor")
    rule_zones = rule_zone_settings(args.zone_set)
    for name, is_random in TRAINING_FREE.items():
        seeds = args.seeds if is_random else [0]
        folder = rule_folder(name, walk, rule_zones)
        for seed in seeds:
            out = args.root / "training_free" / folder / f"seed{seed}"
            out.mkdir(parents=True, exist_ok=True)
            for suite in SUITES:
                res = evaluate_agent(
                    lambda name=name: training_free_agent(name, rule_zones, walk),
                    name,
                    suite,
                    out,
                    seed=seed,
                )
                results.setdefault(name, {}).setdefault(suite, []).append(res)
    summary = {
        m: {s: summarize_seeds(r, n_boot=args.n_boot) for s, r in by.items()}
        for m, by in results.items()
    }
    diffs = {}
    pairs = [(o, "hoz") for o in ("hoz_ea", "hoz_ga", "loat")]
    pairs += [(m, r) for m in ("hoz", "hoz_ea", "hoz_ga", "loat") for r in RULES]
    for a, b in pairs:
        if a in results and b in results:
            diffs[f"{a}-{b}"] = {
                s: paired_seed_difference(results[a][s], results[b][s], n_boot=args.n_boot)
                for s in SUITES
            }
    val_refs = references(args)
    budget = {}
    for method, paths in runs.items():
        budget[method] = []
        for path in paths:
            stages = [
                {
                    "experiment": experiment,
                    "decisions": s["decisions"],
                    "train_seconds": s.get("train_seconds"),
                    "best_val_spl": s["best_val_spl"],
                    "history": s["history"],
                }
                for (experiment, _), s in zip(
                    LEARNED[method], stage_summaries(method, path), strict=True
                )
            ]
            budget[method].append(stages)
    released = {}
    args.release.mkdir(parents=True, exist_ok=True)
    for method, paths in runs.items():
        best = max(range(len(paths)), key=lambda i: budget[method][i][-1]["best_val_spl"])
        best_results = {s: results[method][s][best] for s in SUITES}
        released[method] = {
            "seed": seeds_of[method][best],
            **release(method, paths[best], args.release, best_results),
            "test": {s: summarize_seeds([results[method][s][best]], n_boot=0) for s in SUITES},
        }
    seconds, command = time.time() - t_start, " ".join(["scripts/study.py", *sys.argv[1:]])
    previous = args.docs / "results.json"
    if args.report_only and previous.exists():  # keep the figures of the run that trained
        old = read_json(previous)
        seconds, command = old["study_seconds"], old["command"]
        notes, host = old.get("notes", []), old.get("host")
        numerics = old.get("numerics", "native")
    else:
        notes, host, numerics = [], host_info(), args.numerics
    doc = {
        "command": command,
        "decisions_per_run": args.decisions,
        "algo": args.algo,
        "zone_settings": args.zone_set,
        "lowlevel_actions": args.lowlevel_actions,
        "lowlevel_algo": args.lowlevel_algo,
        "lowlevel_minutes": args.lowlevel_minutes,
        "val_episodes": args.val_episodes,
        "seeds": args.seeds,
        "seeds_by_method": seeds_of,
        "summary": summary,
        "differences": diffs,
        "budget": budget,
        "released": released,
        "study_seconds": seconds,
        "host": host,  # the machine that trained (float rounding depends on its CPU)
        "numerics": numerics,
        "notes": notes,
        "val_references": val_refs,
    }
    atomic_write_json(args.docs / "results.json", doc)
    write_report(doc, args.docs)
    print(f"[study] wrote {args.docs / 'results.md'} in {time.time() - t_start:.0f} s")


if __name__ == "__main__":
    main()
