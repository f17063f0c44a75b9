"""Pictures of zone-level episodes (matplotlib, Agg): the route on the floor grid, a target's
affinities over the map's objects, and the fusion weight gamma along an episode."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from loat_graph.episodes import EpisodeSpec  # noqa: E402
from loat_graph.graph import ZoneGraph  # noqa: E402
from loat_graph.graph.plot import draw_anchor, save_png, zone_map  # noqa: E402
from loat_graph.policy.agent import ZoneAgent  # noqa: E402
from loat_graph.sim.env import GridNavEnv  # noqa: E402
from loat_graph.sim.grid import POSES_PER_CELL  # noqa: E402
from loat_graph.sim.world import World, load_world  # noqa: E402


@dataclass(frozen=True)
class EpisodeRecord:
    """One zone-level episode as run: what the pictures draw.

    Attributes:
        episode: the episode's spec (scene, target, start, shortest path).
        graph: the zone graph the agent used.
        trace: the agent's per-decision trace (``ZoneAgent.run_episode``: zone, steps, path, ...).
        success, steps: the outcome.
        agent: a name for titles.
    """

    episode: EpisodeSpec
    graph: ZoneGraph
    trace: tuple[dict, ...]
    success: bool
    steps: int
    agent: str = ""

    @property
    def world(self) -> World:
        return load_world(self.episode.scene)

    @property
    def gammas(self) -> list[float]:
        return [float(t["gamma"]) for t in self.trace if "gamma" in t]


def record_episode(
    agent: ZoneAgent, episode: EpisodeSpec, seed: int = 0, name: str | None = None
) -> EpisodeRecord:
    """Run ``agent`` on ``episode`` and keep its trace."""
    env = GridNavEnv(load_world(episode.scene), episode.target, episode.start, seed=seed)
    env.reset()
    agent.run_episode(env, seed)
    graph, _ = agent.graphs.get(episode.scene)
    return EpisodeRecord(
        episode,
        graph,
        tuple(agent.trace),
        bool(env.success),
        int(env.steps),
        name or type(agent).__name__,
    )


def plot_episode(rec: EpisodeRecord, path: str | Path | None = None, dpi: int = 90) -> Figure:
    """The episode on the floor grid: cells coloured by zone, anchors (stars, zone ids), the
    chosen subgoals in order (numbered at their anchors), the low-level path (start: circle,
    end: square), and the target's instances (red crosses) with the poses seeing it (red dots).
    Saved as PNG when ``path`` is given."""
    g, world = rec.graph, rec.world
    fig, ax, colours, xz = zone_map(g, dpi, cell_s=34, cell_alpha=0.35)  # xz: (N, 2)
    goal_cells = np.unique(np.flatnonzero(world.goal_mask(rec.episode.target)) // POSES_PER_CELL)
    ax.scatter(
        xz[goal_cells, 0],
        xz[goal_cells, 1],
        s=5,
        color="red",
        alpha=0.6,
        zorder=2,
        label="sees target",
    )
    anchors = xz[np.asarray(g.anchor_pose) // POSES_PER_CELL]
    for k in range(g.n_zones):
        draw_anchor(ax, *anchors[k], colours[k], s=150, linewidths=0.7)
        ax.annotate(
            str(k),
            anchors[k],
            xytext=(5, -9),
            textcoords="offset points",
            fontsize=7,
            color="k",
            zorder=5,
        )
    poses = [p for t in rec.trace for p in t["path"]]
    if poses:
        pts = xz[np.asarray(poses) // POSES_PER_CELL]
        ax.plot(pts[:, 0], pts[:, 1], "-", color="k", lw=1.4, alpha=0.8, zorder=3, label="path")
        ax.scatter(*pts[0], marker="o", s=60, color="w", edgecolors="k", zorder=6, label="start")
        ax.scatter(*pts[-1], marker="s", s=60, color="k", zorder=6, label="end")
    for i, t in enumerate(rec.trace, 1):
        ax.annotate(
            f"{i}",
            anchors[t["zone"]],
            xytext=(-4 - 7 * (i % 2), 6),
            textcoords="offset points",
            fontsize=7,
            weight="bold",
            color="navy",
            bbox={"boxstyle": "round,pad=0.1", "fc": "w", "ec": "navy", "lw": 0.6},
        )
    inst = np.array(
        [
            (o.aabb_center[0], o.aabb_center[2])
            for o in world.scene.objects
            if o.type == rec.episode.target
        ]
    ).reshape(-1, 2)
    ax.scatter(
        inst[:, 0],
        inst[:, 1],
        marker="X",
        s=90,
        color="red",
        edgecolors="k",
        linewidths=0.6,
        zorder=7,
        label=rec.episode.target,
    )
    ep = rec.episode
    ax.set_title(
        f"{rec.agent}: {ep.scene}, target {ep.target} ({'seen' if ep.seen else 'unseen'})"
        f"\n{'success' if rec.success else 'failure'} in {rec.steps} steps, L = "
        f"{ep.shortest_path}; subgoals {[t['zone'] for t in rec.trace]}",
        fontsize=8,
    )
    ax.legend(fontsize=6, loc="best", framealpha=0.8)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def plot_affinities(
    vocab: Sequence[str],
    present: np.ndarray,
    affinities: Mapping[str, np.ndarray],
    target: str,
    near: np.ndarray | None = None,
    top: int = 20,
    path: str | Path | None = None,
    dpi: int = 90,
    title: str = "",
) -> Figure:
    """Grouped bars of each affinity distribution (e.g. E.A., G.A., fused) over the map's
    present objects, sorted by the last one (at most ``top`` objects); object types near a real
    instance of the target (``near``, (V,) bool) are starred and drawn in bold."""
    idx = np.flatnonzero(present)
    order_by = list(affinities.values())[-1]
    idx = idx[np.lexsort((idx, -np.round(order_by[idx], 9)))][:top]
    fig, ax = plt.subplots(figsize=(6.4, 0.22 * len(idx) + 1.3), dpi=dpi)
    n = len(affinities)
    width = 0.8 / max(n, 1)
    y = np.arange(len(idx))
    for j, (name, a) in enumerate(affinities.items()):
        ax.barh(y + (j - (n - 1) / 2) * width, np.asarray(a)[idx], height=width, label=name)
    labels = [vocab[i] + (" *" if near is not None and near[i] else "") for i in idx]
    ax.set_yticks(y, labels, fontsize=6)
    if near is not None:
        for tick, i in zip(ax.get_yticklabels(), idx, strict=True):
            if near[i]:
                tick.set_fontweight("bold")
    ax.invert_yaxis()
    ax.set_xlabel("affinity (sums to 1 over the map's objects)", fontsize=7)
    ax.tick_params(axis="x", labelsize=6)
    ax.set_title(
        title
        or f"affinities to {target}" + (" (* near a real instance)" if near is not None else ""),
        fontsize=8,
    )
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    return save_png(fig, path, dpi)


def plot_gamma(rec: EpisodeRecord, path: str | Path | None = None, dpi: int = 90) -> Figure:
    """The fusion weight gamma (1: all G.A., 0: all E.A.) at each decision of an episode, against
    the low-level step at which the decision was taken."""
    gam = rec.gammas
    if not gam:
        raise ValueError(
            f"plot_gamma: the trace of {rec.agent} on {rec.episode.id} has no gamma "
            "(only PolicyAgent decisions record it)"
        )
    start = np.cumsum([0] + [t["steps"] for t in rec.trace])[: len(gam)]
    fig, ax = plt.subplots(figsize=(5.0, 2.6), dpi=dpi)
    ax.step(start, gam, where="post", color="C0", lw=1.2)
    ax.scatter(start, gam, color="C0", s=18, zorder=3)
    for i, (x, t) in enumerate(zip(start, rec.trace, strict=False), 1):
        ax.annotate(
            f"z{t['zone']}", (x, gam[i - 1]), xytext=(2, 4), textcoords="offset points", fontsize=6
        )
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlim(-1, max(rec.steps, 1) + 1)
    ax.set_xlabel("low-level step", fontsize=7)
    ax.set_ylabel("gamma", fontsize=7)
    ax.tick_params(labelsize=6)
    ep = rec.episode
    ax.set_title(
        f"{rec.agent}: gamma along {ep.scene} / {ep.target} "
        f"({'success' if rec.success else 'failure'}, {rec.steps} steps)",
        fontsize=8,
    )
    fig.tight_layout()
    return save_png(fig, path, dpi)
