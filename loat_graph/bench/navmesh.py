"""Grid shortest paths against AI2-THOR's NavMesh lengths of AllenAct's iTHOR ObjectNav episodes.

The grid's action counts (moves, rotations, Done) are not comparable to metres, so the grid side
is a metric geodesic: Dijkstra on the 8-connected cells of the largest component (edges 0.25 m
and 0.25 * sqrt(2) m, a diagonal only where both orthogonal neighbours are reachable, as for
MoveAhead) from the start cell to the nearest cell within ``reach`` metres (horizontal distance
to the target instance's AABB footprint, the detector's distance rule). See docs/fidelity.md.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from loat_graph.bench.fidelity import match_instance
from loat_graph.scenes import Scene
from loat_graph.sim.grid import largest_component

ALLENACT_DIR = Path("data") / "allenact-ithor-objectnav"
ALLENACT_SPLITS = ("train", "val", "debug")
#: Success distance of the analogue: the detector's 1.5 m to the AABB footprint.
REACH = 1.5
_STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def load_allenact_episodes(root: Path, splits: Sequence[str] = ALLENACT_SPLITS) -> list[dict]:
    """All episodes of ``root/{split}/episodes/*.json.gz`` (gzipped JSON lists)."""
    episodes = []
    for split in splits:
        files = sorted((root / split / "episodes").glob("*.json.gz"))
        if not files:
            raise FileNotFoundError(f"{root / split / 'episodes'}: no *.json.gz episode files")
        for f in files:
            with gzip.open(f, "rt", encoding="utf-8") as fh:
                doc = json.load(fh)
            if not isinstance(doc, list):
                raise ValueError(f"{f}: expected a JSON list of episodes")
            for e in doc:
                e["_split"] = split
            episodes += doc
    return episodes


def metric_grid_graph(cells: np.ndarray, grid_size: float) -> csr_matrix:
    """(N, N) sparse graph of 8-connected cells with edge lengths in metres.

    A diagonal edge needs both orthogonal neighbours (the MoveAhead rule of the pose graph).
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    index = {(int(x), int(z)): i for i, (x, z) in enumerate(cells.tolist())}
    rows, cols, lens = [], [], []
    for dx, dz in _STEPS:
        length = grid_size * (np.sqrt(2.0) if dx and dz else 1.0)
        for i, (x, z) in enumerate(cells.tolist()):
            j = index.get((x + dx, z + dz))
            if j is None:
                continue
            if dx and dz and ((x + dx, z) not in index or (x, z + dz) not in index):
                continue
            rows.append(i)
            cols.append(j)
            lens.append(length)
    n = len(cells)
    return csr_matrix((lens, (rows, cols)), shape=(n, n))


@dataclass(frozen=True)
class PathPair:
    """One AllenAct episode whose start is on the grid: NavMesh and grid lengths in metres.

    ``grid_to_endpoint`` is the geodesic to the NavMesh path's own last point (NaN when that
    point is not a component cell): it checks the path metric alone, without the goal rule.
    ``endpoint_reach`` is the horizontal distance from that last point to the target's AABB
    footprint (NaN without a path).
    """

    scene: str
    object_type: str
    navmesh: float
    grid: float
    grid_to_endpoint: float
    endpoint_reach: float


def _cell_of(p: dict, index: dict, grid_size: float, tol: float) -> int | None:
    cx, cz = round(p["x"] / grid_size), round(p["z"] / grid_size)
    if abs(cx * grid_size - p["x"]) > tol or abs(cz * grid_size - p["z"]) > tol:
        return None
    return index.get((cx, cz))


def scene_path_pairs(
    scene: Scene,
    episodes: Sequence[dict],
    reach: float = REACH,
) -> tuple[list[PathPair], dict[str, int]]:
    """Path pairs of one scene's episodes, and counts of the episodes left out by reason."""
    cells = largest_component(scene.reachable)
    index = {(int(x), int(z)): i for i, (x, z) in enumerate(cells.tolist())}
    g = scene.grid_size
    pos = cells.astype(np.float64) * g  # (N, 2)
    skipped = {"start_off_grid": 0, "no_target_instance": 0, "target_out_of_reach": 0}
    kept, starts = [], []
    for e in episodes:
        c = _cell_of(e["initial_position"], index, g, 1e-6)
        if c is None:
            skipped["start_off_grid"] += 1
        else:
            kept.append(e)
            starts.append(c)
    if not kept:
        return [], skipped
    unique, inverse = np.unique(starts, return_inverse=True)
    dist = dijkstra(metric_grid_graph(cells, g), directed=True, indices=unique)  # (S, N)
    pairs = []
    for e, row in zip(kept, inverse.tolist(), strict=True):
        t = e["target_position"]
        match = match_instance(
            scene, e["object_type"], (t["x"], t["y"], t["z"]), max_distance=np.inf
        )
        if match is None:
            skipped["no_target_instance"] += 1
            continue
        o = scene.objects[match[0]]
        gx = np.maximum(np.abs(pos[:, 0] - o.aabb_center[0]) - o.aabb_size[0] / 2, 0.0)
        gz = np.maximum(np.abs(pos[:, 1] - o.aabb_center[2]) - o.aabb_size[2] / 2, 0.0)
        near = np.hypot(gx, gz) <= reach  # (N,)
        d = dist[row][near]
        if not np.isfinite(d).any():
            skipped["target_out_of_reach"] += 1
            continue
        path = e.get("shortest_path") or []
        end = _cell_of(path[-1], index, g, 1e-3) if path else None
        reach_end = float("nan")
        if path:
            ex = max(abs(path[-1]["x"] - o.aabb_center[0]) - o.aabb_size[0] / 2, 0.0)
            ez = max(abs(path[-1]["z"] - o.aabb_center[2]) - o.aabb_size[2] / 2, 0.0)
            reach_end = float(np.hypot(ex, ez))
        pairs.append(
            PathPair(
                scene=scene.name,
                object_type=e["object_type"],
                navmesh=float(e["shortest_path_length"]),
                grid=float(d.min()),
                grid_to_endpoint=float("nan") if end is None else float(dist[row][end]),
                endpoint_reach=reach_end,
            )
        )
    return pairs, skipped


def _agreement(grid: np.ndarray, nav: np.ndarray) -> dict:
    ok = np.isfinite(grid) & np.isfinite(nav)
    grid, nav = grid[ok], nav[ok]
    pos = nav > 0
    return {
        "episodes": int(len(nav)),
        "pearson": float(np.corrcoef(grid, nav)[0, 1]) if len(nav) > 1 else float("nan"),
        "median_ratio": float(np.median(grid[pos] / nav[pos])) if pos.any() else float("nan"),
        "ratio_episodes": int(pos.sum()),
        "mean_abs_diff_m": float(np.abs(grid - nav).mean()) if len(nav) else float("nan"),
        "zero_navmesh": int((~pos).sum()),
        "zero_navmesh_grid_positive": int(((~pos) & (grid > 0)).sum()),
    }


def navmesh_comparison(
    scenes: Iterable[Scene], episodes: Sequence[dict], reach: float = REACH
) -> dict:
    """Pearson correlation and median grid/NavMesh ratio over episodes whose start is on the grid.

    The ratio leaves out episodes with a NavMesh length of 0 (the start already sees the target).
    """
    by_scene: dict[str, list[dict]] = {}
    for e in episodes:
        by_scene.setdefault(e["scene"], []).append(e)
    scenes = {s.name: s for s in scenes}
    pairs: list[PathPair] = []
    skipped = {"unknown_scene": 0}
    for name, eps in sorted(by_scene.items()):
        if name not in scenes:
            skipped["unknown_scene"] += len(eps)
            continue
        p, s = scene_path_pairs(scenes[name], eps, reach)
        pairs += p
        for k, v in s.items():
            skipped[k] = skipped.get(k, 0) + v
    nav = np.array([p.navmesh for p in pairs])
    grid = np.array([p.grid for p in pairs])
    end = np.array([p.grid_to_endpoint for p in pairs])
    # Where do NavMesh paths end? Near the boundary of the reach disc supports the goal rule.
    ends = np.array([p.endpoint_reach for p in pairs if p.navmesh > 0])
    ends = ends[np.isfinite(ends)]
    endpoint = {
        "episodes": int(len(ends)),
        "median_m": float(np.median(ends)) if len(ends) else float("nan"),
        "share_within_reach": float((ends <= reach + 1e-6).mean()) if len(ends) else float("nan"),
        "share_within_reach_minus_cell": float((ends <= reach - 0.25).mean())
        if len(ends)
        else float("nan"),
    }
    per_type = {}
    for t in sorted({p.object_type for p in pairs}):
        sel = np.array([p.object_type == t for p in pairs])
        a = _agreement(grid[sel], nav[sel])
        per_type[t] = {k: a[k] for k in ("episodes", "pearson", "median_ratio")}
    return {
        "episodes_total": len(episodes),
        "skipped": skipped,
        "reach_m": reach,
        "goal_rule": _agreement(grid, nav),
        "same_endpoint": _agreement(end, nav),
        "navmesh_endpoint_to_target": endpoint,
        "per_type": per_type,
    }
