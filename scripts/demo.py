#!/usr/bin/env python
"""The main job (run through scripts/demo.sh): build the zone graphs, evaluate the released
checkpoints and the training-free baselines on the long test trials (L >= 5) of both suites,
print the tables and write the pictures. The training-free zone agents run on the released
policies' zone graphs and walk goals (read from the released HOZ checkpoint), as in the study.

    scripts/demo.sh                  # everything, a few minutes on 2 cores
    python scripts/demo.py --all     # all test episodes instead of the long trials only

Outputs: outputs/demo/graphs/ (zone graphs, priors), outputs/demo/<suite>_<method>.json,
outputs/demo/img/ (an episode, affinities and gamma of the released LOAT checkpoint).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

from loat_graph.a3c.method import load_agent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import evaluate, markdown_table
from loat_graph.graph.zones import ZoneSettings
from loat_graph.io import atomic_write_json
from loat_graph.metrics import LONG_TRIAL, results_to_json
from loat_graph.paths import REPO_ROOT, data_dir
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.study.methods import training_free_agent

TRAINING_FREE = [
    "random",
    "random_zone",
    "nearest_unvisited",
    "llm_greedy",
    "llm_greedy_weighted",
    "oracle_zone",
    "oracle",
]
RELEASED_ORDER = ["savn", "hoz_lowlevel", "hoz", "hoz_ea", "hoz_ga", "loat"]


def released_zone_settings(ckpts: dict[str, Path]) -> tuple[list[str], str]:
    """The released HOZ policy's zone graphs (``ZoneSettings`` KEY=VALUE, those that differ from
    the defaults) and walk goal, read from its checkpoint's run settings, so the training-free
    zone agents are evaluated on the same graphs and walks as the released policies (as in
    docs/results.md); the defaults without a released HOZ."""
    if "hoz" not in ckpts:
        return [], "anchor"
    config = read_checkpoint(ckpts["hoz"])["config"]
    default = asdict(ZoneSettings())
    zones = [f"{k}={v}" for k, v in config["graph"].items() if default.get(k) != v]
    return zones, config.get("walk_goal", "anchor")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "outputs" / "demo")
    ap.add_argument("--n-boot", type=int, default=500)
    ap.add_argument("--all", action="store_true", help="all test episodes, not only L >= 5")
    args = ap.parse_args()
    t0 = time.time()
    py = sys.executable
    print("== building the zone graphs of all 120 scenes (loat-build-graphs)", flush=True)
    subprocess.run(
        [py, "-m", "loat_graph.cli.build_graphs", f"out={args.out / 'graphs'}", "progress=false"],
        check=True,
    )
    ckpts = {p.stem: p for p in sorted((data_dir() / "checkpoints").glob("*.pt"))}
    released = [m for m in RELEASED_ORDER if m in ckpts] + sorted(set(ckpts) - set(RELEASED_ORDER))
    if not released:
        print("no released checkpoints in data/checkpoints (run scripts/study.sh)")
    zones, walk = released_zone_settings(ckpts)
    print(
        f"== training-free zone agents on the released policies' settings: {zones} walk_goal={walk}"
    )
    for suite in ("hoz22", "small"):
        episodes = load_episodes(suite_episode_file(suite, "test"))
        if not args.all:
            episodes = [e for e in episodes if e.shortest_path >= LONG_TRIAL]
        rows = {}
        for name in TRAINING_FREE + released:
            agent = (
                load_agent(ckpts[name]) if name in ckpts else training_free_agent(name, zones, walk)
            )
            label = f"{name} (released checkpoint)" if name in ckpts else name
            summary, results = evaluate(agent, episodes, n_boot=args.n_boot, progress=False)
            rows[label] = summary
            atomic_write_json(
                args.out / f"{suite}_{name}.json", {**summary, "episodes": results_to_json(results)}
            )
            print(f"  {suite}: {label} done ({time.time() - t0:.0f} s)", flush=True)
        what = "all test episodes" if args.all else f"test, long trials (L >= {LONG_TRIAL})"
        print(
            f"\n## {suite}, {what}: {len(episodes)} episodes; SR/SPL in %, 95% clustered "
            "bootstrap intervals\n"
        )
        print(markdown_table(rows))
        print()
    if "loat" in ckpts:
        print("== pictures of the released LOAT checkpoint", flush=True)
        subprocess.run(
            [
                py,
                str(REPO_ROOT / "scripts" / "render_examples.py"),
                "--checkpoint",
                str(ckpts["loat"]),
                "--out",
                str(args.out / "img"),
            ],
            check=True,
        )
    print(f"\ndemo finished in {time.time() - t0:.0f} s; results and pictures in {args.out}/")


if __name__ == "__main__":
    main()
