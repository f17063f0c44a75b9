"""The robustness table: methods evaluated under the exact, realistic and harsh detectors, with
SR, SPL, long-trial SR/SPL (clustered 95% intervals), the false-Done rate and paired differences.

    .venv/bin/python scripts/robustness.py --suite small --split test \\
        --methods nearest_unvisited=agent:nearest_unvisited oracle=agent:oracle_zone \\
                  hoz=checkpoint:runs/hoz/best.pt loat=checkpoint:runs/loat/best.pt \\
        --reperception 2,3,2 --pair loat,hoz --doc docs/robustness.md --json /tmp/robustness.json

A method is ``NAME=agent:CONF`` (``conf/agent/CONF.yaml``) or ``NAME=checkpoint:PATH`` (the
name may be left out). ``--reperception VIEWS,PROBES,FORGET`` adds each zone agent once more with
re-perception on (``loat_graph.sim.detector_confirm.Reperception``); ``--pair A,B`` adds A - B
on the same episodes under each detector. ``--limit N`` evaluates the first N episodes only
(quick checks; intervals then mean little).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DETECTORS = ("exact", "realistic", "harsh")


def parse_method(spec: str) -> tuple[str, str, str]:
    """(name, kind, value) of ``[NAME=]agent:CONF`` or ``[NAME=]checkpoint:PATH``."""
    name, _, rest = spec.rpartition("=")
    kind, sep, value = rest.partition(":")
    if not sep or kind not in ("agent", "checkpoint") or not value:
        raise ValueError(f"--methods {spec!r}: expected NAME=agent:CONF or NAME=checkpoint:PATH")
    return name or (value if kind == "agent" else Path(value).stem), kind, value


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
        required=True,
        help="NAME=agent:CONF or NAME=checkpoint:PATH, one or more",
    )
    p.add_argument("--detectors", nargs="+", default=list(DETECTORS), choices=DETECTORS)
    p.add_argument("--suite", default="small")
    p.add_argument("--split", default="test", choices=["val", "test"])
    p.add_argument("--limit", type=int, default=None, help="first N episodes (quick runs)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--reperception",
        default=None,
        metavar="VIEWS,PROBES,FORGET",
        help="also evaluate every zone agent with re-perception (e.g. 2,3,2)",
    )
    p.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="A,B",
        help="paired difference A - B under each detector (repeatable)",
    )
    p.add_argument("--doc", type=Path, required=True, help="write the Markdown report here")
    p.add_argument("--json", type=Path, default=None, help="also write summaries and episodes")
    p.add_argument("--progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from hydra import compose, initialize_config_module
    from hydra.utils import instantiate

    from loat_graph.cli.evaluate import build_agent
    from loat_graph.episodes import load_episodes, suite_episode_file
    from loat_graph.eval.evaluate import run_episodes
    from loat_graph.io import atomic_write, atomic_write_json
    from loat_graph.metrics import paired_difference, results_to_json, summarize
    from loat_graph.policy.agent import ZoneAgent
    from loat_graph.sim.detector_confirm import Reperception

    try:
        methods = [parse_method(m) for m in args.methods]
        names = [m[0] for m in methods]
        if len(set(names)) != len(names):
            raise ValueError(f"--methods: duplicate names {names}")
        pairs = [tuple(p.split(",")) for p in args.pair]
        for p in pairs:
            if len(p) != 2 or not set(p) <= set(names):
                raise ValueError(f"--pair {','.join(p)}: expected A,B among {names}")
        settings = [("off", Reperception())]
        if args.reperception:
            try:
                values = [int(v) for v in args.reperception.split(",")]
                settings.append((args.reperception, Reperception(*values)))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"--reperception {args.reperception!r}: {exc}") from None
        path = suite_episode_file(args.suite, args.split)
        episodes = load_episodes(path)[: args.limit] if args.limit else load_episodes(path)
        with initialize_config_module("loat_graph.conf", version_base="1.3"):
            detectors = {
                d: instantiate(compose("eval", overrides=[f"detector={d}"]).detector)
                for d in args.detectors
            }
            agents = {}
            for name, kind, value in methods:
                cfg = compose("eval", overrides=[f"{kind}={value}"])
                agents[name] = build_agent(cfg)[0]
    except (FileNotFoundError, ValueError) as exc:
        print(f"robustness.py: {exc}", file=sys.stderr)
        return 2

    rows, results = [], {}
    t0 = time.time()
    for name, agent in agents.items():
        for label, rp in settings:
            if rp.confirms or rp.forget_after:
                if not isinstance(agent, ZoneAgent):
                    continue  # a low-level agent issues its own Done: no re-perception
                agent.reperception = rp
            for det_name, det in detectors.items():
                res = run_episodes(
                    agent,
                    episodes,
                    args.seed,
                    det,
                    progress=args.progress,
                    desc=f"{name}/{det_name}/{label}",
                )
                results[(name, det_name, label)] = res
                s = summarize(res, n_boot=args.n_boot, seed=args.seed)
                rows.append(
                    {
                        "method": name,
                        "detector": det_name,
                        "reperception": label,
                        "summary": s,
                        "episodes": results_to_json(res),
                    }
                )
                print(
                    f"{name:24s} {det_name:10s} re-perception {label:8s} SR {_fmt(s['sr'])} "
                    f"SPL {_fmt(s['spl'])} false Done {_fmt(s['false_done_rate'])}",
                    flush=True,
                )
            if isinstance(agent, ZoneAgent):
                agent.reperception = Reperception()
    diffs = []
    for a, b in pairs:
        for label, _ in settings:
            for det_name in detectors:
                ra, rb = results.get((a, det_name, label)), results.get((b, det_name, label))
                if ra is None or rb is None:
                    continue
                diffs.append(
                    {
                        "a": a,
                        "b": b,
                        "detector": det_name,
                        "reperception": label,
                        **{
                            m: paired_difference(
                                ra,
                                rb,
                                metric="sr" if m == "sr" else "spl",
                                long_only=m == "spl_long",
                                n_boot=args.n_boot,
                                seed=args.seed,
                            )
                            for m in ("sr", "spl", "spl_long")
                        },
                    }
                )
    command = " ".join(["scripts/robustness.py", *(argv if argv is not None else sys.argv[1:])])
    doc = [
        "# Robustness to detector noise",
        "",
        f"Suite `{args.suite}`, split `{args.split}`, {len(episodes)} episodes"
        f"{f' (first {args.limit} only)' if args.limit else ''}; seed {args.seed}; "
        f"{args.n_boot} clustered-bootstrap resamples (scenes within room types, then episodes) "
        "for the 95% intervals. Percentages. Detectors: `conf/detector/` (docs/detectors.md); the "
        "strict Done stays: a Done where the target is not truly visible fails, and *false "
        "Done* is the share of episodes that ended so. Re-perception "
        "(`VIEWS,PROBES,FORGET`): docs/detectors.md.",
        "",
        f"Command: `{command}` ({time.time() - t0:.0f} s).",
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
    text = "\n".join(doc)
    atomic_write(args.doc, lambda tmp: Path(tmp).write_text(text))
    print(f"wrote {args.doc}")
    if args.json is not None:
        atomic_write_json(args.json, {"command": command, "rows": rows, "pairs": diffs})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
