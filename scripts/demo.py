#!/usr/bin/env python
"""The main job: evaluate the agents on the committed test episodes of both suites, print tables.

Writes docs/img/ pictures and outputs/demo/*.json. Run through scripts/demo.sh.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.agents import OracleAgent, RandomAgent
from loat_graph.eval.evaluate import evaluate, markdown_table
from loat_graph.io import atomic_write_json
from loat_graph.metrics import results_to_json


def agents() -> dict:
    return {"random": RandomAgent(), "oracle (shortest path)": OracleAgent()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("outputs/demo"))
    ap.add_argument("--n-boot", type=int, default=500)
    args = ap.parse_args()
    t0 = time.time()
    for suite in ("hoz22", "small"):
        episodes = load_episodes(suite_episode_file(suite, "test"))
        rows = {}
        for name, agent in agents().items():
            summary, results = evaluate(agent, episodes, n_boot=args.n_boot, progress=False)
            rows[name] = summary
            atomic_write_json(args.out / f"{suite}_test_{name.split()[0]}.json",
                              {**summary, "episodes": results_to_json(results)})
        print(f"\n## {suite}, test split ({len(episodes)} episodes; SR/SPL in %, 95% clustered "
              "bootstrap intervals)\n")
        print(markdown_table(rows))
    print(f"\ndemo finished in {time.time() - t0:.0f} s; JSON in {args.out}/")


if __name__ == "__main__":
    main()
