"""Replay recorded episodes through the robot runtime (``loat_graph.runtime.Navigator``) and
check that its decisions are the in-simulator agent's.

    .venv/bin/python scripts/replay.py --checkpoint runs/loat/best.pt /tmp/trajectories/*.jsonl

For each file: the zones the navigator chose, whether it stopped where the simulated agent
issued Done, and "match" when both agree with the recording. Exit status 1 when any file does
not match, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("trajectories", type=Path, nargs="+", help="files of record_trajectory.py")
    p.add_argument(
        "--checkpoint",
        type=Path,
        required=True,
        help="the zone-policy checkpoint that recorded them",
    )
    p.add_argument("--unknown-categories", default="map", choices=["map", "refuse"])
    p.add_argument("--json", type=Path, default=None, help="write the per-file outcomes here")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from loat_graph.io import atomic_write_json
    from loat_graph.runtime.trajectory import navigator_for, read_trajectory, replay

    rows, mismatches = [], 0
    try:
        for path in args.trajectories:
            traj = read_trajectory(path)
            nav = navigator_for(traj, args.checkpoint, unknown_categories=args.unknown_categories)
            res = replay(traj, nav)
            sim = traj.header
            match = (
                list(res.decisions) == sim["decisions"]
                and list(res.decided_at) == sim["decided_at"]
                and res.found == sim["outcome"]["called_done"]
                and res.updates == len(traj.steps)
            )
            mismatches += not match
            rows.append(
                {
                    "file": str(path),
                    "match": match,
                    "decisions": list(res.decisions),
                    "sim_decisions": sim["decisions"],
                    "found": res.found,
                    "sim_done": sim["outcome"]["called_done"],
                    "updates": res.updates,
                    "poses": len(traj.steps),
                }
            )
            print(
                f"{path}: {'match' if match else 'MISMATCH'}: navigator {list(res.decisions)} "
                f"stop={res.stopped} found={res.found} after {res.updates}/{len(traj.steps)} "
                f"poses; simulator {sim['decisions']} done={sim['outcome']['called_done']}"
            )
    except (FileNotFoundError, ValueError) as exc:
        print(f"replay.py: {exc}", file=sys.stderr)
        return 2
    if args.json is not None:
        atomic_write_json(
            args.json, {"checkpoint": str(args.checkpoint), "files": rows, "mismatches": mismatches}
        )
    print(json.dumps({"files": len(rows), "mismatches": mismatches}))
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
