"""A picture of a zone graph: the floor grid coloured by zone, anchors, edges and object labels."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from loat_graph.graph.zones import ZoneGraph  # noqa: E402
from loat_graph.scenes import Scene  # noqa: E402
from loat_graph.sim.grid import HEADING_STEPS, POSES_PER_CELL  # noqa: E402


def cell_zone(graph: ZoneGraph) -> np.ndarray:
    """(N,) zone most of a cell's 16 poses belong to (ties: lowest zone)."""
    per_cell = graph.pose_zone.reshape(-1, POSES_PER_CELL)
    counts = np.stack([(per_cell == k).sum(1) for k in range(graph.n_zones)], 1)  # (N, K)
    return counts.argmax(1)


def plot_zone_graph(
    graph: ZoneGraph, scene: Scene | None = None, path: str | Path | None = None, dpi: int = 80
) -> Figure:
    """Draw ``graph``; with ``scene``, label each recorded category at its instances' mean
    position in the colour of the zone it is attached to. Saved as PNG when ``path`` is given."""
    cmap = plt.get_cmap("tab10" if graph.n_zones <= 10 else "tab20")
    colours = [cmap(k % cmap.N) for k in range(graph.n_zones)]
    xz = graph.cells * graph.grid_size
    fig, ax = plt.subplots(figsize=(5.6, 5.6), dpi=dpi)
    zc = cell_zone(graph)
    ax.scatter(
        xz[:, 0], xz[:, 1], c=[colours[z] for z in zc], marker="s", s=38, alpha=0.45, linewidths=0
    )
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
        ax.scatter(
            [ax_],
            [az_],
            marker="*",
            s=160,
            color=colours[k],
            edgecolors="k",
            linewidths=0.8,
            zorder=4,
        )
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
    if path is not None:
        from loat_graph.io import atomic_write

        atomic_write(path, lambda p: fig.savefig(p, format="png", dpi=dpi))
        plt.close(fig)
    return fig
