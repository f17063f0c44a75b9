"""How a zone policy spends its decisions, and where its failed episodes go: every decision is an
anchor walk to a zone not chosen before (``new``), a walk back to a chosen one (``revisit``),
or a local search / turn in the zone the agent is in (``search``).

    .venv/bin/python scripts/failure_modes.py --checkpoint loat_graph/data/checkpoints/hoz.pt \\
        --suite small --split val --long-only --json /tmp/failures.json

It runs the policy greedily over the committed episodes with ``evaluate_vec`` (the batched zone
environment: the same outcomes as ``loat-eval``'s agent, ``tests/a3c/test_sync.py``; ``--sample
SEED`` samples instead), counts the failures (all
at the step limit: the controller's Done is only issued on sight) and, for failed and
successful episodes, their rooms, the decisions and actions of each kind, the episodes that end in a loop
(the last 6 decisions choose at most 2 zones) and the decisions that took one action (a turn
in a zone with no cell left to reach). Val split by default: analysis, not selection.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from loat_graph.a3c.config import RunConfig  # noqa: E402
from loat_graph.a3c.zone_method import ZoneMethod, run_tables  # noqa: E402
from loat_graph.episodes import load_episodes, suite_episode_file  # noqa: E402
from loat_graph.io import atomic_write_json  # noqa: E402
from loat_graph.metrics import summarize  # noqa: E402
from loat_graph.policy.checkpoint import read_checkpoint  # noqa: E402
from loat_graph.policy.vec_zone_env import evaluate_vec  # noqa: E402
from loat_graph.sim.world import load_world  # noqa: E402


def trace(
    model, episodes, cfg: RunConfig, sample: int | None = None
) -> tuple[list, list[list[tuple]]]:
    """``evaluate_vec``'s outcomes of ``model`` on ``episodes`` (greedy, or sampling with seed
    ``sample``) and, per episode, its decisions as (zone, kind, actions); the zone graphs, prior
    and walk goals are the run's (``cfg``, as ``load_agent`` reads them)."""
    tables = run_tables(cfg, [load_world(n) for n in sorted({e.scene for e in episodes})])
    log: list[list[tuple]] = [[] for _ in episodes]

    def record(ids, zones, searched, chosen_before, steps) -> None:
        for i, z, sr, cb, st in zip(ids, zones, searched, chosen_before, steps, strict=True):
            kind = "search" if sr else ("revisit" if cb else "new")
            log[int(i)].append((int(z), kind, int(st)))

    gen = None if sample is None else torch.Generator().manual_seed(sample)
    with torch.no_grad():
        results = evaluate_vec(
            model, tables, episodes, n=len(episodes), generator=gen, on_decision=record
        )
    return results, log


def summary(results, log) -> dict:
    out: dict = {"n": len(results), "spl": summarize(results, n_boot=0)["spl"]}
    for name, ok in (("failed", False), ("succeeded", True)):
        idx = [i for i, r in enumerate(results) if bool(r.success) == ok]
        decisions, actions = Counter(), Counter()
        loops = turns = 0
        for i in idx:
            for _zone, kind, steps in log[i]:
                decisions[kind] += 1
                actions[kind] += steps
            turns += sum(1 for _z, _k, steps in log[i] if steps == 1)
            tail = [z for z, _k, _s in log[i][-6:]]
            loops += len(tail) == 6 and len(set(tail)) <= 2
        out[name] = {
            "episodes": len(idx),
            "scenes": dict(Counter(results[i].scene for i in idx).most_common()),
            "decisions": dict(decisions),
            "actions": dict(actions),
            "ending_in_a_loop": loops,
            "one_action_decisions": turns,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True, help="a zone-policy checkpoint")
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="val", choices=["val", "test"])
    ap.add_argument("--long-only", action="store_true", help="episodes with shortest path >= 5")
    ap.add_argument("--limit", type=int, default=None, help="first N episodes (quick looks)")
    ap.add_argument(
        "--sample", type=int, default=None, help="sample actions with this seed (default: argmax)"
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    doc = read_checkpoint(args.checkpoint)
    model = ZoneMethod.model_from_checkpoint(doc).eval()
    cfg = RunConfig.from_dict(doc["config"])  # the run's inputs, as load_agent reads them
    episodes = load_episodes(suite_episode_file(args.suite, args.split))
    if args.long_only:
        episodes = [e for e in episodes if e.shortest_path >= 5]
    episodes = episodes[: args.limit]
    results, log = trace(model, episodes, cfg, args.sample)
    s = {
        "checkpoint": str(args.checkpoint),
        "suite": args.suite,
        "split": args.split,
        "long_only": args.long_only,
        "sample": args.sample,
        **summary(results, log),
    }
    print(json.dumps(s, indent=1))
    if args.json is not None:
        atomic_write_json(args.json, s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
