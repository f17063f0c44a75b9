"""The robustness table: methods evaluated under the exact, realistic and harsh detectors, with
SR, SPL, long-trial SR/SPL (clustered 95% intervals), the false-Done rate and paired differences.

    .venv/bin/python scripts/robustness.py --methods rules oracle --fresh --jobs 2
    .venv/bin/python scripts/robustness.py --methods learned          # merged into the table

A method is ``NAME=agent:CONF`` (``conf/agent/CONF.yaml``; ``+KEY=VALUE`` loat-eval overrides may
follow, e.g. ``agent:potential_pose+walk_goal=pose_model+agent.settings.n_zones=16``),
``NAME=checkpoint:PATH`` (the name may be left out), or a group: ``rules`` (random_zone, nearest_unvisited, llm_greedy,
llm_greedy_weighted, potential, potential_lookahead), ``learned`` (the released zone policies
hoz, hoz_ea, hoz_ga, loat in ``loat_graph/data/checkpoints/``), ``oracle`` (oracle_zone),
``lowlevel`` (the released savn and hoz_lowlevel checkpoints, not in ``all``) and ``all`` (the
default: rules, learned, oracle).

Results are **merged** into ``--json`` (default ``docs/robustness.json.gz``, every episode's
outcome of every row, gzipped when the name ends in ``.gz``): the rows of the methods
evaluated now replace their old rows, the others are kept, and the table and the paired
differences (``--pair A,B``, remembered in the JSON; ``loat,hoz`` always) are rebuilt from all
rows. A JSON of other settings (suite, split, seed, bootstrap, limit) is refused unless
``--fresh`` starts a new one. ``--doc`` (default ``docs/robustness.md``) gets the table between
the markers ``<!-- robustness.py:begin -->`` and ``<!-- robustness.py:end -->``; the text around
them is kept (a doc without the markers is written anew).

``--reperception VIEWS,PROBES,FORGET`` (default 2,3,2; ``none`` for none) adds each zone agent
once more with re-perception on (``loat_graph.sim.detector_confirm.Reperception``) under the
detectors of ``--reperception-detectors`` (default realistic and harsh). A learned zone policy
without re-perception is evaluated by the batched zone environment (``evaluate_vec``: the same
outcomes as ``loat-eval``'s agent, episode by episode, ``tests/eval/test_vec_detector.py``);
``--no-batched`` runs it episode by episode. ``--limit N`` evaluates the first N episodes only
(quick checks; intervals then mean little). ``--jobs N`` runs N evaluations at a time.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.study.methods import LEARNED_ZONE as LEARNED  # noqa: E402
from loat_graph.study.methods import LOW_LEVEL as LOWLEVEL  # noqa: E402
from loat_graph.study.methods import ZONE_RULES as RULES  # noqa: E402

DETECTORS = ("exact", "realistic", "harsh")
ORDER = (*RULES, *LEARNED, "oracle_zone", *LOWLEVEL)
BEGIN, END = "<!-- robustness.py:begin -->", "<!-- robustness.py:end -->"
#: The settings a merged JSON must share.
SETTINGS = ("suite", "split", "seed", "n_boot", "limit")


def _checkpoint(name: str) -> str:
    from loat_graph.paths import data_dir

    return f"{name}=checkpoint:{data_dir() / 'checkpoints' / f'{name}.pt'}"


def groups() -> dict[str, list[str]]:
    rules = [f"{n}=agent:{n}" for n in RULES]
    learned = [_checkpoint(n) for n in LEARNED]
    oracle = ["oracle_zone=agent:oracle_zone"]
    return {
        "rules": rules,
        "learned": learned,
        "oracle": oracle,
        "lowlevel": [_checkpoint(n) for n in LOWLEVEL],
        "all": rules + learned + oracle,
    }


def parse_method(spec: str) -> tuple[str, str, str]:
    """(name, kind, value) of ``[NAME=]agent:CONF[+KEY=VALUE...]`` (loat-eval overrides after
    the agent, e.g. ``agent:potential_pose+walk_goal=pose_model+agent.settings.n_zones=16``) or
    ``[NAME=]checkpoint:PATH``."""
    from loat_graph.cli.evaluate import split_agent_spec

    head, sep, value = spec.partition(":")
    name, _, kind = head.rpartition("=")
    bad_sets = False
    if kind == "agent":
        try:
            split_agent_spec(value)
        except ValueError:
            bad_sets = True
    if not sep or kind not in ("agent", "checkpoint") or not value or bad_sets:
        raise ValueError(
            f"--methods {spec!r}: expected NAME=agent:CONF[+KEY=VALUE...], "
            f"NAME=checkpoint:PATH or a group ({', '.join(groups())})"
        )
    return name or (value if kind == "agent" else Path(value).stem), kind, value


def make_agent(kind: str, value: str):  # noqa: ANN201 - any Agent
    """The agent of a parsed method: ``loat-eval agent=CONF KEY=VALUE...`` (``walk_goal``
    applied as loat-eval applies it) or ``loat-eval checkpoint=PATH``."""
    from loat_graph.cli.evaluate import agent_from_overrides, split_agent_spec

    conf, sets = split_agent_spec(value) if kind == "agent" else (value, [])
    return agent_from_overrides([f"{kind}={conf}", *sets])


def expand(specs: list[str]) -> list[tuple[str, str, str]]:
    """The methods of ``--methods``: groups expanded, a bare study name (``hoz``,
    ``llm_greedy``) to its agent or released checkpoint."""
    g = groups()
    known = {s.split("=", 1)[0]: s for s in g["all"] + g["lowlevel"]}
    out: list[tuple[str, str, str]] = []
    for spec in specs:
        for s in g.get(spec, [known.get(spec, spec)]):
            m = parse_method(s)
            if m[0] not in [x[0] for x in out]:
                out.append(m)
    return out


def _fmt(x: float | None, ci: tuple[float, float] | None = None) -> str:
    if x is None:
        return "-"
    return f"{100 * x:.1f}" + (f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if ci else "")


def table(rows: list[dict]) -> str:
    """The Markdown table of the rows (one per method, detector and re-perception setting)."""
    out = [
        "| method | detector | re-perception | n | SR | SPL | n (L>=5) | SR (L>=5) | "
        "SPL (L>=5) | false Done |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["summary"]
        out.append(
            f"| {r['method']} | {r['detector']} | {r['reperception']} | {s['n']} | "
            f"{_fmt(s['sr'], s['sr_ci'])} | {_fmt(s['spl'], s['spl_ci'])} | "
            f"{s['n_long']} | {_fmt(s['sr_long'], s['sr_long_ci'])} | "
            f"{_fmt(s['spl_long'], s['spl_long_ci'])} | {_fmt(s['false_done_rate'])} |"
        )
    return "\n".join(out)


def pair_table(pairs: list[dict]) -> str:
    out = [
        "| difference | detector | re-perception | SR | SPL | SPL (L>=5) |",
        "|---|---|---|---|---|---|",
    ]
    for p in pairs:
        cells = [_fmt(p[m]["mean"], p[m]["ci"]) for m in ("sr", "spl", "spl_long")]
        out.append(
            f"| {p['a']} - {p['b']} | {p['detector']} | {p['reperception']} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--methods",
        nargs="+",
        default=["all"],
        help="NAME=agent:CONF, NAME=checkpoint:PATH or a group (rules, learned, oracle, "
        "lowlevel, all; default all)",
    )
    p.add_argument("--detectors", nargs="+", default=list(DETECTORS), choices=DETECTORS)
    p.add_argument("--suite", default="small")
    p.add_argument("--split", default="test", choices=["val", "test"])
    p.add_argument("--limit", type=int, default=None, help="first N episodes (quick runs)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--reperception",
        default="2,3,2",
        metavar="VIEWS,PROBES,FORGET",
        help="also evaluate every zone agent with re-perception (default 2,3,2; none: off)",
    )
    p.add_argument(
        "--reperception-detectors",
        nargs="+",
        default=["realistic", "harsh"],
        choices=DETECTORS,
        help="the detectors of the re-perception rows (default realistic harsh)",
    )
    p.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="A,B",
        help="paired difference A - B under each detector (repeatable; loat,hoz always)",
    )
    p.add_argument("--doc", type=Path, default=Path("docs/robustness.md"))
    p.add_argument("--json", type=Path, default=Path("docs/robustness.json.gz"))
    p.add_argument("--fresh", action="store_true", help="do not merge with the existing JSON")
    p.add_argument("--no-batched", action="store_true", help="learned rows episode by episode")
    p.add_argument("--jobs", type=int, default=1, help="evaluations run at a time (default 1)")
    p.add_argument("--progress", action="store_true")
    return p


# -- the evaluations (module-level so that forked workers see them) ---------------------------
_STATE: dict = {}


def _evaluate(task: tuple[str, str, str]) -> dict:
    """One (method, detector, re-perception) evaluation: its row."""
    import torch

    from loat_graph.eval.evaluate import run_episodes
    from loat_graph.metrics import results_to_json, summarize
    from loat_graph.policy.agent import PolicyAgent, ZoneAgent
    from loat_graph.sim.detector_confirm import Reperception

    torch.set_num_threads(1)
    name, det_name, label = task
    args, episodes = _STATE["args"], _STATE["episodes"]
    agent, det = _STATE["agents"][name], _STATE["detectors"][det_name]
    rp = _STATE["settings"][label]
    t0 = time.time()
    batched = (
        not args.no_batched
        and isinstance(agent, PolicyAgent)
        and label == "off"
        and not agent.look_around
        and agent.deterministic
    )
    if batched:
        from loat_graph.policy.vec_zone_env import ZoneTables, evaluate_vec
        from loat_graph.sim.world import load_world

        worlds = [load_world(n, det) for n in sorted({e.scene for e in episodes})]
        tables = ZoneTables(worlds, agent.graphs, walk_goal=agent.walk_goal)
        res = evaluate_vec(agent.policy, tables, episodes, n=128, seed=args.seed)
    else:
        if isinstance(agent, ZoneAgent):
            agent.reperception = rp
        res = run_episodes(
            agent,
            episodes,
            args.seed,
            det,
            progress=args.progress,
            desc=f"{name}/{det_name}/{label}",
        )
        if isinstance(agent, ZoneAgent):
            agent.reperception = Reperception()
    s = summarize(res, n_boot=args.n_boot, seed=args.seed)
    seconds = time.time() - t0
    print(
        f"{name:24s} {det_name:10s} re-perception {label:8s} SR {_fmt(s['sr'])} "
        f"SPL {_fmt(s['spl'])} false Done {_fmt(s['false_done_rate'])} ({seconds:.0f} s"
        f"{', batched' if batched else ''})",
        flush=True,
    )
    return {
        "method": name,
        "detector": det_name,
        "reperception": label,
        "summary": s,
        "seconds": seconds,
        "batched": batched,
        "episodes": results_to_json(res),
    }


def _row_key(r: dict) -> tuple:
    m = r["method"]
    rank = ORDER.index(m) if m in ORDER else len(ORDER)
    return (rank, m, r["reperception"] != "off", r["reperception"], DETECTORS.index(r["detector"]))


def differences(rows: list[dict], pairs: list[tuple[str, str]], n_boot: int, seed: int) -> list:
    from loat_graph.metrics import EpisodeResult, paired_difference

    by = {(r["method"], r["detector"], r["reperception"]): r for r in rows}
    labels = sorted({r["reperception"] for r in rows}, key=lambda x: (x != "off", x))
    out = []
    for a, b in pairs:
        for label in labels:
            for det in DETECTORS:
                ra, rb = by.get((a, det, label)), by.get((b, det, label))
                if ra is None or rb is None:
                    continue
                ea = [EpisodeResult(**e) for e in ra["episodes"]]
                eb = [EpisodeResult(**e) for e in rb["episodes"]]
                out.append(
                    {
                        "a": a,
                        "b": b,
                        "detector": det,
                        "reperception": label,
                        **{
                            m: paired_difference(
                                ea,
                                eb,
                                metric="sr" if m == "sr" else "spl",
                                long_only=m == "spl_long",
                                n_boot=n_boot,
                                seed=seed,
                            )
                            for m in ("sr", "spl", "spl_long")
                        },
                    }
                )
    return out


def write_doc(path: Path, body: str) -> None:
    from loat_graph.io import atomic_write

    region = f"{BEGIN}\n{body.strip()}\n{END}"
    old = path.read_text() if path.exists() else ""
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        text = head + region + rest.split(END, 1)[1]
    else:
        text = f"# Robustness to detector noise\n\n{region}\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from hydra.utils import instantiate

    from loat_graph.conf.schema import compose
    from loat_graph.episodes import load_episodes, suite_episode_file
    from loat_graph.io import atomic_write_json, read_json
    from loat_graph.sim.detector_confirm import Reperception

    t_start = time.time()
    settings_now = {
        "suite": args.suite,
        "split": args.split,
        "seed": args.seed,
        "n_boot": args.n_boot,
        "limit": args.limit,
    }
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs {args.jobs}: must be >= 1")
        methods = expand(args.methods)
        names = [m[0] for m in methods]
        old = {"rows": [], "pair_specs": [], "runs": []}
        if args.json.exists() and not args.fresh:
            old = read_json(args.json)
            theirs = old.get("settings")
            if theirs != settings_now:
                raise ValueError(
                    f"{args.json}: made with settings {theirs}, this run has {settings_now}; "
                    "pass --fresh to start a new table (or the same settings to merge)"
                )
        pairs = [tuple(p) for p in old.get("pair_specs", [])]
        for spec in [*args.pair, "loat,hoz"]:
            p = tuple(spec.split(","))
            if len(p) != 2:
                raise ValueError(f"--pair {spec}: expected A,B")
            if p not in pairs:
                pairs.append(p)
        settings = {"off": Reperception()}
        if args.reperception and args.reperception != "none":
            try:
                values = [int(v) for v in args.reperception.split(",")]
                settings[args.reperception] = Reperception(*values)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"--reperception {args.reperception!r}: {exc}") from None
        path = suite_episode_file(args.suite, args.split)
        episodes = load_episodes(path)[: args.limit] if args.limit else load_episodes(path)
        detectors = {d: instantiate(compose("eval", [f"detector={d}"]).detector) for d in DETECTORS}
        agents = {name: make_agent(kind, value) for name, kind, value in methods}
    except (FileNotFoundError, ValueError) as exc:
        print(f"robustness.py: {exc}", file=sys.stderr)
        return 2

    from loat_graph.policy.agent import ZoneAgent

    tasks = []
    for name in names:
        for label in settings:
            if label != "off" and not isinstance(agents[name], ZoneAgent):
                continue  # a low-level agent issues its own Done: no re-perception
            for det in args.detectors:
                if label != "off" and det not in args.reperception_detectors:
                    continue
                tasks.append((name, det, label))
    _STATE.update(args=args, episodes=episodes, agents=agents, detectors=detectors)
    _STATE["settings"] = settings
    if args.jobs > 1:
        with mp.get_context("fork").Pool(args.jobs) as pool:
            new_rows = pool.map(_evaluate, tasks, chunksize=1)
    else:
        new_rows = [_evaluate(t) for t in tasks]
    fresh = {(r["method"], r["detector"], r["reperception"]) for r in new_rows}
    rows = [
        r
        for r in old.get("rows", [])
        if (r["method"], r["detector"], r["reperception"]) not in fresh
    ]
    rows = sorted(rows + new_rows, key=_row_key)
    diffs = differences(rows, pairs, args.n_boot, args.seed)
    seconds = time.time() - t_start
    command = " ".join(["scripts/robustness.py", *(argv if argv is not None else sys.argv[1:])])
    runs = [*old.get("runs", []), {"command": command, "seconds": round(seconds), "methods": names}]
    per_method: dict[str, float] = {}
    for r in rows:
        per_method[r["method"]] = per_method.get(r["method"], 0.0) + r.get("seconds", 0.0)
    doc = [
        f"Suite `{args.suite}`, split `{args.split}`, {len(episodes)} episodes"
        f"{f' (first {args.limit} only)' if args.limit else ''}; seed {args.seed}; "
        f"{args.n_boot} clustered-bootstrap resamples (scenes within room types, then episodes) "
        "for the 95% intervals. Percentages. Detectors: `conf/detector/` (docs/detectors.md); the "
        "strict Done stays: a Done where the target is not truly visible fails, and *false "
        "Done* is the share of episodes that ended so. Re-perception "
        "(`VIEWS,PROBES,FORGET`, docs/detectors.md) only for zone agents and the noisy "
        "detectors. The learned rows are the released checkpoints "
        "(`loat_graph/data/checkpoints/`); without re-perception they ran in the batched zone "
        "environment (the same outcomes as `loat-eval`, episode by episode). The low-level "
        "baselines (savn, hoz_lowlevel) are not in the table unless a run below names them.",
        "",
        "Written by (`.venv/bin/python` on this project's 2-core machine, shared with other "
        "jobs; each run merges its rows into `docs/robustness.json.gz`):",
        "",
        *[f"- `{r['command']}` ({r['seconds']} s)" for r in runs],
        "",
        "Evaluation time per method, all its rows (CPU seconds of one process): "
        + ", ".join(f"{m} {s:.0f} s" for m, s in per_method.items())
        + ".",
        "",
        table(rows),
        "",
    ]
    if diffs:
        doc += [
            "Paired differences on the same episodes (95% clustered intervals):",
            "",
            pair_table(diffs),
            "",
        ]
    write_doc(args.doc, "\n".join(doc))
    print(f"wrote {args.doc}")
    atomic_write_json(
        args.json,
        {
            "settings": settings_now,
            "runs": runs,
            "pair_specs": [list(p) for p in pairs],
            "rows": rows,
            "pairs": diffs,
        },
        indent=None,
    )
    print(f"wrote {args.json} ({seconds:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
