"""Record simulated episodes as JSON lines for the robot runtime: every pose a zone agent
reached and what the detector reported there (format: ``loat_graph.runtime.trajectory``).

    .venv/bin/python scripts/record_trajectory.py --checkpoint runs/loat/best.pt \\
        --suite small --split val --limit 3 --detector realistic --out /tmp/trajectories

One file per episode, ``OUT/<episode id>.jsonl``; ``scripts/replay.py`` feeds them to a
``loat_graph.runtime.Navigator``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", type=Path, help="a zone-policy checkpoint (loat-train)")
    who.add_argument("--agent", help="a zone agent of conf/agent/ (e.g. nearest_unvisited)")
    p.add_argument("--suite", default="small", help="committed suite (default small)")
    p.add_argument("--split", default="val", choices=["val", "test"])
    p.add_argument("--episodes", type=Path, default=None, help="an episode file instead")
    p.add_argument(
        "--episode-id",
        action="append",
        default=None,
        help="record this episode (repeatable; default: the first --limit)",
    )
    p.add_argument("--limit", type=int, default=1, help="first N episodes (default 1)")
    p.add_argument(
        "--detector",
        default="exact",
        choices=["exact", "realistic", "harsh"],
        help="conf/detector preset (default exact)",
    )
    p.add_argument("--seed", type=int, default=0, help="loat-eval's seed (default 0)")
    p.add_argument("--confirm-views", type=int, default=1, help="re-perception (default 1: off)")
    p.add_argument("--probes", type=int, default=3)
    p.add_argument("--forget-after", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="folder for the .jsonl files")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from hydra.utils import instantiate

    from loat_graph.cli.evaluate import build_agent
    from loat_graph.conf.schema import compose
    from loat_graph.episodes import load_episodes, suite_episode_file
    from loat_graph.runtime.trajectory import record_episode, write_trajectory
    from loat_graph.sim.detector_confirm import Reperception

    overrides = [f"detector={args.detector}"]
    overrides += [f"checkpoint={args.checkpoint}"] if args.checkpoint else [f"agent={args.agent}"]
    cfg = compose("eval", overrides)
    try:
        agent, name = build_agent(cfg)
        detector = instantiate(cfg.detector)
        agent.reperception = Reperception(args.confirm_views, args.probes, args.forget_after)
        path = args.episodes or suite_episode_file(args.suite, args.split)
        episodes = load_episodes(path)
        if args.episode_id:
            by_id = {e.id: e for e in episodes}
            missing = [i for i in args.episode_id if i not in by_id]
            if missing:
                raise ValueError(f"{path}: no episode {missing[0]!r}")
            episodes = [by_id[i] for i in args.episode_id]
        else:
            episodes = episodes[: args.limit]
        args.out.mkdir(parents=True, exist_ok=True)
        for ep in episodes:
            traj = record_episode(agent, ep, detector, seed=args.seed)
            out = write_trajectory(args.out / f"{ep.id}.jsonl", traj)
            o = traj.header["outcome"]
            print(
                f"{out}: {len(traj.steps)} poses, {len(traj.header['decisions'])} decisions, "
                f"success={o['success']} ({name}, detector={args.detector})"
            )
    except (FileNotFoundError, ValueError) as exc:
        print(f"record_trajectory.py: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
