#!/usr/bin/env python
"""Test-set outcomes of groups of runs or agents side by side, with paired clustered intervals of
their differences (the study's statistics, ``loat_graph.study.aggregate``), for runs outside the
study's own tables (a setting tried on val, measured once on test; nothing is selected here).

A group is NAME=SOURCE[,SOURCE...]; a SOURCE is a run folder holding ``best.pt`` (evaluated
greedily, outcomes kept in the folder as ``test_<suite>.json``, as scripts/study.py does and
reuses), ``untrained:RUN`` (the untrained policy of that run folder's settings and seed, kept under
``--cache``), or ``agent:NAME`` (a loat-eval agent, its outcomes kept under ``--cache``), with
``+KEY=VALUE`` loat-eval overrides appended (``agent:potential_pose+walk_goal=pose_model+agent.
settings.n_zones=16``: its walks ending at the pose model's goals, on 16-zone graphs). Each
later group is compared with the first, episode by episode (seed means):

    .venv/bin/python scripts/paired_test.py --suite small --json docs/pose_prior_test.json \\
        pose=runs/pose_s0,runs/pose_s1,runs/pose_s2 \\
        hoz=runs/study/hoz/seed0/hoz,runs/study/hoz/seed1/hoz,runs/study/hoz/seed2/hoz \\
        potential_pose=agent:potential_pose llm_greedy_weighted=agent:llm_greedy_weighted

``--split val`` reads the committed val episodes instead (kept as ``val_<suite>.json``), for a
choice made on val. ``--held-out SUITE`` marks the val episodes whose target is among that
suite's ``unseen`` classes as unseen, for runs trained on it (``loat-train
suite=study_holdout``: twelve seen classes of ``small`` held out of training), so that the
differences are also given for the held-out classes: a val-only stand-in for the test's unseen
classes, which no choice may read (docs/training.md, "Thirteenth sweep"). ``--pose-model FILE``
reads that file's pose models (``target_prior=pose_model`` and ``walk_goal=pose_model``) instead
of the shipped ones, e.g. models fit without the held-out classes (``python -m
loat_graph.baselines.pose_belief --suite study_holdout``), so that the held-out classes are new
to the pose model too; the agents' outcomes are then kept under ``--cache``'s
``pose_model-<sha256>`` folder, and a run is evaluated only with the pose models it was trained
reading (its ``pose_model.json``, written by ``scripts/pose_screen.py --train``; none: the
shipped ones).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from study import evaluate_agent  # noqa: E402

from loat_graph.a3c.method import load_agent  # noqa: E402
from loat_graph.cli.evaluate import split_agent_spec  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.eval.evaluate import run_episodes  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.study.aggregate import paired_seed_difference, summarize_seeds  # noqa: E402
from loat_graph.suites import load_suite  # noqa: E402


def outcomes(
    source: str, suite: str, cache: Path, limit: int | None = None, split: str = "test"
) -> list:
    """The ``split`` outcomes of one source (see the module docstring); with ``limit``, of the
    first ``limit`` episodes, evaluated afresh and not kept."""
    if source.startswith("agent:"):
        spec = source.removeprefix("agent:")
        try:
            name, sets = split_agent_spec(spec)
        except ValueError:
            raise SystemExit(f"{source}: expected agent:NAME[+KEY=VALUE...]") from None

        def make():  # noqa: ANN202 - an Agent
            return eval_agent(name, sets)

        out = cache / spec
    elif source.startswith("untrained:"):
        run = Path(source.removeprefix("untrained:"))
        ck = untrained_of(run, cache)
        make, out = (lambda: load_agent(ck)), ck.parent
    else:
        run = Path(source)
        if not (run / "best.pt").exists() and not (run / f"{split}_{suite}.json").exists():
            raise SystemExit(f"{run}: no best.pt and no {split}_{suite}.json")
        check_pose_model(run)
        make, out = (lambda: load_agent(run / "best.pt")), run
    if limit is not None:
        episodes = load_episodes(suite_episode_file(suite, split))[:limit]
        return run_episodes(make(), episodes, progress=False)
    out.mkdir(parents=True, exist_ok=True)
    return evaluate_agent(make, source, suite, out, split=split)


#: ``pose_model_record`` of the ``--pose-model`` file this process reads (None: the shipped one).
POSE_MODEL: dict | None = None


def use_pose_model(path: Path) -> dict:
    """Read ``path``'s pose models instead of the shipped ones in this process; returns its
    record (file, sha256, the fit's meta)."""
    global POSE_MODEL
    from pose_screen import pose_model_record

    from loat_graph.baselines import pose_belief

    if not path.exists():
        raise SystemExit(f"--pose-model {path}: no such file")
    POSE_MODEL = pose_model_record(path)
    pose_belief.default_pose_model_path = lambda: path
    return POSE_MODEL


def pose_model_cache(cache: Path, record: dict) -> Path:
    """Where agents' outcomes with the ``--pose-model`` file of ``record`` are kept."""
    return cache / f"pose_model-{record['sha256'][:16]}"


def untrained_of(run: Path, cache: Path) -> Path:
    """The untrained policy of run folder ``run``'s settings and seed (its ``config.json``),
    written once under ``cache/untrained/``; the run's pose models are checked as for the run."""
    import hashlib

    from loat_graph.a3c.config import RunConfig
    from loat_graph.runtime.checkpoints import untrained_run_checkpoint

    path = run / "config.json"
    if not path.exists():
        raise SystemExit(f"untrained:{run}: no config.json (not a loat-train run folder)")
    check_pose_model(run)
    text = path.read_bytes()
    ck = cache / "untrained" / hashlib.sha256(text).hexdigest()[:16] / "untrained.pt"
    if not ck.exists():
        ck.parent.mkdir(parents=True, exist_ok=True)
        untrained_run_checkpoint(ck, RunConfig.from_dict(json.loads(text)))
    return ck


def check_pose_model(run: Path) -> None:
    """Refuse a run trained reading other pose models than this evaluation reads."""
    f = run / "pose_model.json"
    trained = json.loads(f.read_text())["sha256"] if f.exists() else None
    here = POSE_MODEL["sha256"] if POSE_MODEL else None
    if trained != here:
        raise SystemExit(
            f"{run}: trained reading the pose models {trained or 'shipped with the package'}, "
            f"but this evaluation reads {here or 'the shipped ones'}; give --pose-model with "
            "the file it was trained with (its pose_model.json)"
        )


def mark_held_out(results: list, held_out: tuple[str, ...]) -> list:
    """The outcomes with those whose target is in ``held_out`` marked unseen (unchanged, not
    copied, when nothing is held out)."""
    if not held_out:
        return results
    return [dataclasses.replace(r, seen=r.seen and r.target not in held_out) for r in results]


def eval_agent(name: str, sets: list[str]):  # noqa: ANN201 - an Agent
    """``loat-eval agent=NAME KEY=VALUE...``'s agent (``walk_goal`` applied as loat-eval does)."""
    from loat_graph.cli.evaluate import agent_from_overrides

    return agent_from_overrides([f"agent={name}", *sets])


def _spl(part: dict | None) -> str:
    """A summary's SPL to 3 decimals, '-' where it has no trials."""
    return f"{part['spl']:.3f}" if part and "spl" in part else "-"


def parse_group(text: str) -> tuple[str, list[str]]:
    name, sep, sources = text.partition("=")
    if not sep or not name or not sources:
        raise SystemExit(f"group {text!r}: expected NAME=SOURCE[,SOURCE...]")
    return name, sources.split(",")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("groups", nargs="+", help="NAME=SOURCE[,SOURCE...]")
    ap.add_argument("--suite", default="small")
    ap.add_argument("--cache", type=Path, default=Path("runs") / "paired_test")
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--limit", type=int, default=None, help="first N episodes (not kept)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--split", choices=("test", "val"), default="test")
    ap.add_argument("--held-out", default=None, help="a suite whose unseen classes to mark")
    ap.add_argument(
        "--pose-model", type=Path, default=None, help="read this pose model file, not the shipped"
    )
    args = ap.parse_args(argv)
    record = use_pose_model(args.pose_model) if args.pose_model else None
    if record:
        args.cache = pose_model_cache(args.cache, record)
    if args.held_out and args.split != "val":
        raise SystemExit("--held-out marks val episodes: give --split val")
    held = load_suite(args.held_out).unseen if args.held_out else ()
    if args.held_out and not held:
        raise SystemExit(f"--held-out {args.held_out}: the suite has no unseen classes")
    groups = dict(parse_group(g) for g in args.groups)
    runs = {
        n: [
            mark_held_out(outcomes(s, args.suite, args.cache, args.limit, args.split), held)
            for s in src
        ]
        for n, src in groups.items()
    }
    doc: dict = {
        "suite": args.suite,
        "split": args.split,
        "held_out": list(held),
        "groups": groups,
        **({"pose_model": record} if record else {}),
        "summary": {},
        "vs_first": {},
    }
    print("| group | seeds | SR | SPL | SR (L>=5) | SPL (L>=5) |")
    print("|---|---|---|---|---|---|")
    for name, r in runs.items():
        s = summarize_seeds(r, n_boot=args.n_boot)
        doc["summary"][name] = {"all": s["all"], "long": s["long"], "per_seen": s["per_seen"]}
        a, lo = s["all"], s["long"]
        long = f"{lo['sr']:.3f} | {_spl(lo)}" if "sr" in lo else "- | -"  # no L>=5 trials
        print(f"| {name} | {len(r)} | {a['sr']:.3f} | {a['spl']:.3f} | {long} |")
    for name in runs:
        per = doc["summary"][name]["per_seen"]
        if "unseen" in per:
            seen, unseen = per.get("seen", {}), per["unseen"]
            print(
                f"{name}: SPL seen {_spl(seen.get('all'))} (L>=5 {_spl(seen.get('long'))}), "
                f"unseen {_spl(unseen.get('all'))} (L>=5 {_spl(unseen.get('long'))})"
            )
    first = next(iter(runs))
    for name, r in list(runs.items())[1:]:
        d = paired_seed_difference(runs[first], r, n_boot=args.n_boot)
        doc["vs_first"][name] = d
        for part in ("all", "long", "seen_long", "unseen_long", "unseen"):
            if part not in d:
                continue
            b, ci = d[part], d[part]["spl_ci"]
            label = part.replace("_", " ")
            print(
                f"{first} - {name}, {label} SPL: {b['spl']:+.3f} [{ci[0]:+.3f}, {ci[1]:+.3f}] "
                f"({b['n']} trials)"
            )
    if args.json:
        atomic_write_json(args.json, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
