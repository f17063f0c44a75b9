#!/usr/bin/env python
"""Render a few test episodes as pictures: the route on the floor grid, the target's affinities
over the map's objects at the first decision, and gamma along the episode (LOAT checkpoints).

    python scripts/render_examples.py --checkpoint runs/loat_stage2/best.pt --out docs/img/examples
    python scripts/render_examples.py --out docs/img/examples      # no checkpoint: llm_greedy

Episodes: per room type, the first long trial (L >= --min-length) of an unseen target of the
suite's test episodes (seen targets where a room type has no unseen one).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from loat_graph.a3c.method import load_agent
from loat_graph.baselines import LLMGreedyAgent
from loat_graph.baselines.affinities import module_affinities, near_target
from loat_graph.episodes import EpisodeSpec, load_episodes, suite_episode_file
from loat_graph.eval.evaluate import episode_seed
from loat_graph.policy.agent import PolicyAgent, ZoneAgent
from loat_graph.scenes import vocabulary
from loat_graph.sim.world import load_world
from loat_graph.viz import plot_affinities, plot_episode, plot_gamma, record_episode

MAX_BYTES = 200_000


def pick_episodes(episodes: list[EpisodeSpec], per_room: int, min_length: int) -> list[EpisodeSpec]:
    """Per room type, the first ``per_room`` long trials of distinct targets, unseen first."""
    out: list[EpisodeSpec] = []
    for room in dict.fromkeys(e.room_type for e in episodes):
        pool = [e for e in episodes if e.room_type == room and e.shortest_path >= min_length]
        pool = [e for e in pool if not e.seen] + [e for e in pool if e.seen]
        chosen: list[EpisodeSpec] = []
        for e in pool:
            if len(chosen) < per_room and e.target not in {c.target for c in chosen}:
                chosen.append(e)
        out += chosen
    return out


def first_decision_affinities(
    agent: ZoneAgent,
    trace: list[dict],
    target: int,
) -> dict[str, np.ndarray]:
    """The affinity distributions at the episode's first decision, for the bar plot."""
    info = trace[0]
    if isinstance(agent, PolicyAgent):
        mode = agent.policy.affinity_mode
        if mode == "none":
            return {}
        a_e, a_g = module_affinities(agent.policy, target, info["present"])
        named = {"ea": {"E.A.": a_e}, "ga": {"G.A.": a_g}}.get(mode)
        if named is not None:
            return named
        return {"E.A.": a_e, "G.A.": a_g, f"LOAT (gamma {info['gamma']:.2f})": info["affinity"]}
    if "affinity" in info:
        return {"G.A. (table)": info["affinity"]}
    return {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--checkpoint", default=None, help="a trained policy (default: llm_greedy)")
    ap.add_argument("--out", default="docs/img/examples", help="directory of the PNGs")
    ap.add_argument("--suite", default="small")
    ap.add_argument("--split", default="test")
    ap.add_argument("--per-room", type=int, default=1, help="episodes per room type")
    ap.add_argument("--min-length", type=int, default=8, help="shortest path of the episodes")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    if args.checkpoint:
        agent = load_agent(args.checkpoint)
        path = Path(args.checkpoint)
        name = f"{path.parent.name}/{path.name}"
        # runs/<run>/best.pt is tagged by its run; a released file (data/checkpoints/loat.pt) by
        # its own name
        tag = path.parent.name if path.stem in ("best", "last") else path.stem
    else:
        agent, name, tag = LLMGreedyAgent(), "llm_greedy", "llm_greedy"
    if not isinstance(agent, ZoneAgent):
        raise ValueError(
            f"{args.checkpoint}: renders need a zone-level agent, got {type(agent).__name__}"
        )
    vocab = vocabulary()
    out = Path(args.out)
    episodes = pick_episodes(
        load_episodes(suite_episode_file(args.suite, args.split)), args.per_room, args.min_length
    )
    written = []
    for ep in episodes:
        rec = record_episode(agent, ep, episode_seed(args.seed, ep.id), name)
        stem = f"{tag}-{ep.scene}-{ep.target}"
        written.append(out / f"{stem}-episode.png")
        plot_episode(rec, written[-1])
        aff = first_decision_affinities(agent, list(rec.trace), vocab.index(ep.target))
        if aff:
            present = np.asarray(rec.trace[0].get("present", next(iter(aff.values())) > 0))
            near = near_target(load_world(ep.scene).scene, ep.target, vocab)
            written.append(out / f"{stem}-affinities.png")
            plot_affinities(
                vocab,
                present,
                aff,
                ep.target,
                near,
                path=written[-1],
                title=f"{name}: affinities to {ep.target} in {ep.scene}, first "
                "decision (* near a real instance)",
            )
        if rec.gammas:
            written.append(out / f"{stem}-gamma.png")
            plot_gamma(rec, written[-1])
        print(
            f"{ep.id} {ep.scene} {ep.target} L={ep.shortest_path}: "
            f"{'success' if rec.success else 'failure'} in {rec.steps} steps"
        )
    for p in written:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise ValueError(f"{p}: {size} bytes, over the {MAX_BYTES} limit; lower the dpi")
        print(f"wrote {p} ({size // 1000} KB)")


if __name__ == "__main__":
    main()
