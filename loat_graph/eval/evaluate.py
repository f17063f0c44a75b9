"""The evaluation loop: one agent over a list of episodes, with a progress bar and a table."""

from __future__ import annotations

import zlib
from collections.abc import Sequence

from tqdm import tqdm

from loat_graph.episodes import EpisodeSpec
from loat_graph.eval.agents import Agent
from loat_graph.metrics import EpisodeResult, summarize
from loat_graph.sim.env import GridNavEnv
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world


def episode_seed(seed: int, episode_id: str) -> int:
    """A per-episode seed that does not depend on the order episodes are run in."""
    return (seed * 1_000_003 + zlib.crc32(episode_id.encode())) % (2**31)


def run_episodes(
    agent: Agent,
    episodes: Sequence[EpisodeSpec],
    seed: int = 0,
    detector: DetectorConfig | None = None,
    progress: bool = True,
    desc: str = "eval",
) -> list[EpisodeResult]:
    results = []
    for ep in tqdm(episodes, desc=desc, disable=not progress, unit="ep"):
        world = load_world(ep.scene, detector)
        s = episode_seed(seed, ep.id)
        env = GridNavEnv(world, ep.target, ep.start, seed=s)
        env.reset()
        if env.shortest_path != ep.shortest_path:
            raise ValueError(
                f"episode {ep.id}: file says shortest path {ep.shortest_path}, the "
                f"simulator computes {env.shortest_path} (scene data or detector "
                "settings differ from the ones that generated the episodes)"
            )
        agent.run_episode(env, s)
        results.append(
            EpisodeResult.of(
                ep, env.success, env.steps, false_done=env.called_done and not env.success
            )
        )
    return results


def _fmt(x: float | None, ci: tuple[float, float] | None) -> str:
    if x is None:
        return "-"
    return f"{100 * x:.1f}" + (f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if ci else "")


def markdown_table(rows: dict[str, dict], with_ci: bool = True) -> str:
    """Rows of ``summarize`` outputs as a Markdown table (percentages, 95% intervals)."""
    head = "| method | n | SR | SPL | n (L>=5) | SR (L>=5) | SPL (L>=5) |\n|---|---|---|---|---|---|---|"
    lines = [head]
    for name, s in rows.items():
        ci = {
            k: s.get(k) if with_ci else None
            for k in ("sr_ci", "spl_ci", "sr_long_ci", "spl_long_ci")
        }
        lines.append(
            f"| {name} | {s['n']} | {_fmt(s['sr'], ci['sr_ci'])} | "
            f"{_fmt(s['spl'], ci['spl_ci'])} | {s['n_long']} | "
            f"{_fmt(s['sr_long'], ci['sr_long_ci'])} | "
            f"{_fmt(s['spl_long'], ci['spl_long_ci'])} |"
        )
    return "\n".join(lines)


def evaluate(
    agent: Agent,
    episodes: Sequence[EpisodeSpec],
    seed: int = 0,
    detector: DetectorConfig | None = None,
    n_boot: int = 1000,
    progress: bool = True,
) -> tuple[dict, list[EpisodeResult]]:
    results = run_episodes(agent, episodes, seed, detector, progress)
    return summarize(results, n_boot=n_boot, seed=seed), results
