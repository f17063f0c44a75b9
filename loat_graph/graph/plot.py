"""A picture of a zone graph: the floor grid coloured by zone, anchors, edges and object labels."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from loat_graph.graph.zones import ZoneGraph  # noqa: E402
from loat_graph.io import atomic_write  # noqa: E402
from loat_graph.scenes import Scene  # noqa: E402
from loat_graph.sim.grid import HEADING_STEPS, POSES_PER_CELL  # noqa: E402


def cell_zone(graph: ZoneGraph) -> np.ndarray:
    """(N,) zone most of a cell's 16 poses belong to (ties: lowest zone)."""
    per_cell = graph.pose_zone.reshape(-1, POSES_PER_CELL)
    counts = np.stack([(per_cell == k).sum(1) for k in range(graph.n_zones)], 1)  # (N, K)
    return counts.argmax(1)


def zone_map(
    graph: ZoneGraph, dpi: int, cell_s: float, cell_alpha: float
) -> tuple[Figure, Axes, list, np.ndarray]:
    """The base of the pictures on the floor grid: a square figure whose cells are coloured by
    zone (:func:`cell_zone`, markers of size ``cell_s`` and opacity ``cell_alpha``). Returns the
    figure, its axes, the zones' colours and the cells' (N, 2) positions in metres."""
    cmap = plt.get_cmap("tab10" if graph.n_zones <= 10 else "tab20")
    colours = [cmap(k % cmap.N) for k in range(graph.n_zones)]
    xz = graph.cells * graph.grid_size
    fig, ax = plt.subplots(figsize=(5.6, 5.6), dpi=dpi)
    ax.scatter(
        xz[:, 0],
        xz[:, 1],
        c=[colours[z] for z in cell_zone(graph)],
        marker="s",
        s=cell_s,
        alpha=cell_alpha,
        linewidths=0,
    )
    return fig, ax, colours, xz


def draw_anchor(ax: Axes, x: float, z: float, colour: object, s: float, linewidths: float) -> None:
    """A zone's anchor: a star in the zone's colour, edged in black."""
    ax.scatter(
        [x], [z], marker="*", s=s, color=colour, edgecolors="k", linewidths=linewidths, zorder=4
    )


def save_png(fig: Figure, path: str | Path | None, dpi: int) -> Figure:
    """``fig``, written as PNG to ``path`` (atomically) and closed when ``path`` is given."""
    if path is not None:
        atomic_write(path, lambda p: fig.savefig(p, format="png", dpi=dpi))
        plt.close(fig)
    return fig


def plot_zone_graph(
    graph: ZoneGraph, scene: Scene | None = None, path: str | Path | None = None, dpi: int = 80
) -> Figure:
    """Draw ``graph``; with ``scene``, label each recorded category at its instances' mean
    position in the colour of the zone it is attached to. Saved as PNG when ``path`` is given."""
    fig, ax, colours, xz = zone_map(graph, dpi, cell_s=38, cell_alpha=0.45)
    for i in range(graph.n_zones):
        for j in range(i + 1, graph.n_zones):
            w = graph.proximity[i, j]
            if w > 0:
                (x0, z0), (x1, z1) = graph.centroid[i], graph.centroid[j]
                ax.plot([x0, x1], [z0, z1], color="0.25", lw=0.6 + 8 * w, alpha=0.6, zorder=2)
    for k in range(graph.n_zones):
        pid = int(graph.anchor_pose[k])
        cell, rest = divmod(pid, POSES_PER_CELL)
        (ax_, az_), (dx, dz) = xz[cell], HEADING_STEPS[rest // 2] * 0.18
        draw_anchor(ax, ax_, az_, colours[k], s=160, linewidths=0.8)
        ax.annotate(
            "",
            (ax_ + dx, az_ + dz),
            (ax_, az_),
            zorder=4,
            arrowprops={"arrowstyle": "->", "lw": 1.0, "color": "k"},
        )
        cx, cz = graph.centroid[k]
        ax.text(
            cx,
            cz,
            str(k),
            fontsize=9,
            weight="bold",
            ha="center",
            va="center",
            zorder=5,
            bbox={"boxstyle": "circle,pad=0.15", "fc": "w", "ec": colours[k], "lw": 1.5},
        )
    if scene is not None:
        for cat, k in sorted(graph.object_zone.items()):
            pos = np.array([(o.position[0], o.position[2]) for o in scene.objects if o.type == cat])
            if len(pos):
                x, z = pos.mean(0)
                ax.plot([x], [z], "x", color=colours[k], ms=4, zorder=3)
                ax.text(
                    x,
                    z,
                    cat,
                    fontsize=5.5,
                    color=colours[k],
                    zorder=3,
                    ha="left",
                    va="bottom",
                    weight="bold",
                )
    s = graph.settings
    ax.set_title(
        f"{graph.scene} ({graph.room_type}): {graph.n_zones} zones, "
        f"{s.get('method')}, map prior {s.get('map_prior')}",
        fontsize=8,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    return save_png(fig, path, dpi)
