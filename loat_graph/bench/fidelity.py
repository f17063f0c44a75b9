"""How faithful the grid benchmark is to AI2-THOR: metadata against layouts, the detector against
ALFRED's openable poses, eligibility per scene and the distribution of shortest paths.

The object metadata (procthor's dump) and the layouts (alfworld's reachable grid and openable
poses) come from different AI2-THOR versions, so receptacles are matched by type and nearest
position, never by id string.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from loat_graph.episodes import EpisodeSpec
from loat_graph.scenes import Scene
from loat_graph.sim.grid import largest_component
from loat_graph.sim.visibility import DetectorConfig, hidden_instances, visibility_at
from loat_graph.sim.world import World

#: An openable pose's receptacle must be within this horizontal distance (m) of a metadata object.
MATCH_DISTANCE = 1.0
#: A matched receptacle farther than this (m, horizontally) from the ALFRED id position moved.
MOVED_DISTANCE = 0.1
#: Objects whose AABB bottom is below this height (metres) stand on the floor and could block.
FLOOR_STANDING_BOTTOM = 0.3
#: "Long trials" (HOZ): episodes whose shortest path is at least this many actions.
LONG_TRIAL = 5


def match_instance(
    scene: Scene, object_type: str, position: Sequence[float], max_distance: float = MATCH_DISTANCE
) -> tuple[int, float, float] | None:
    """The instance of ``object_type`` that ``position`` (x, y, z) refers to, or None.

    Candidates lie within ``max_distance`` metres horizontally; the nearest in 3D wins (stacked
    drawers share x and z). The gate is horizontal because the y of an object's pivot differs
    between AI2-THOR versions for some objects (FloorPlan3's SideTable: 0.04 m apart in x, z
    and 1.02 m in 3D).

    Returns:
        (instance index, horizontal distance, 3D distance).
    """
    p = np.asarray(position, dtype=np.float64)
    best: tuple[int, float, float] | None = None
    for i, o in enumerate(scene.objects):
        if o.type != object_type:
            continue
        q = np.asarray(o.position, dtype=np.float64)
        d_xz = float(np.hypot(q[0] - p[0], q[2] - p[2]))
        d_3d = float(np.linalg.norm(q - p))
        if d_xz <= max_distance and (best is None or d_3d < best[2]):
            best = (i, d_xz, d_3d)
    return best


@dataclass(frozen=True)
class OpenableCheck:
    """One ALFRED openable pose checked against the metadata and the detector.

    ``instance`` is -1 and ``visible`` False when no metadata object matched; the distances are
    between the position in ALFRED's objectId and the matched object, horizontal and 3D.
    """

    scene: str
    object_type: str
    instance: int
    match_distance: float
    match_distance_3d: float
    visible: bool
    on_grid: bool
    in_component: bool

    @property
    def matched(self) -> bool:
        return self.instance >= 0

    @property
    def moved(self) -> bool:
        return self.matched and self.match_distance > MOVED_DISTANCE


def _cell_set(cells: np.ndarray) -> set[tuple[int, int]]:
    return {(int(x), int(z)) for x, z in np.asarray(cells).reshape(-1, 2).tolist()}


def _on_cells(xz: Sequence[float], cells: set[tuple[int, int]], grid_size: float) -> bool:
    cx, cz = round(xz[0] / grid_size), round(xz[1] / grid_size)
    on = abs(cx * grid_size - xz[0]) < 1e-6 and abs(cz * grid_size - xz[1]) < 1e-6
    return on and (cx, cz) in cells


def check_openable_poses(scene: Scene, cfg: DetectorConfig | None = None) -> list[OpenableCheck]:
    """Is each openable pose's receptacle visible from that pose (the pose's own heading and
    horizon, which may be -30, looking up)?"""
    cfg = cfg or DetectorConfig()
    reachable = _cell_set(scene.reachable)
    component = _cell_set(largest_component(scene.reachable))
    out = []
    for p in scene.openable_poses:
        match = match_instance(scene, p.object_type, p.object_position)
        visible = False
        if match is not None:
            vis = visibility_at(
                scene, np.array([p.position]), cfg, rotations=[p.rotation], horizons=(p.horizon,)
            )  # (1, 1, 1, M)
            visible = bool(vis[0, 0, 0, match[0]])
        out.append(
            OpenableCheck(
                scene=scene.name,
                object_type=p.object_type,
                instance=-1 if match is None else match[0],
                match_distance=float("nan") if match is None else match[1],
                match_distance_3d=float("nan") if match is None else match[2],
                visible=visible,
                on_grid=_on_cells(p.position, reachable, scene.grid_size),
                in_component=_on_cells(p.position, component, scene.grid_size),
            )
        )
    return out


def openable_summary(checks: Sequence[OpenableCheck]) -> dict:
    """Recall of the detector on matched openable poses, overall and per type where it fails."""
    matched = [c for c in checks if c.matched]
    n_vis = sum(c.visible for c in matched)
    by_type: dict[str, list[OpenableCheck]] = defaultdict(list)
    for c in matched:
        by_type[c.object_type].append(c)
    failing = {
        t: {
            "poses": len(cs),
            "visible": sum(c.visible for c in cs),
            "recall": sum(c.visible for c in cs) / len(cs),
        }
        for t, cs in sorted(by_type.items())
        if not all(c.visible for c in cs)
    }
    n = len(checks)
    return {
        "poses": n,
        "matched": len(matched),
        "unmatched": n - len(matched),
        "unmatched_per_type": dict(
            sorted(Counter(c.object_type for c in checks if not c.matched).items())
        ),
        "visible": n_vis,
        "recall": n_vis / len(matched) if matched else float("nan"),
        "recall_per_failing_type": failing,
        "failures": [
            {"scene": c.scene, "object_type": c.object_type} for c in matched if not c.visible
        ],
        "moved": sum(c.moved for c in checks),
        "moved_3d": sum(c.matched and c.match_distance_3d > MOVED_DISTANCE for c in checks),
        "moved_per_type": dict(sorted(Counter(c.object_type for c in checks if c.moved).items())),
        "share_on_grid": sum(c.on_grid for c in checks) / n if n else float("nan"),
        "share_in_component": sum(c.in_component for c in checks) / n if n else float("nan"),
    }


@dataclass(frozen=True)
class FootprintConflict:
    """A floor-standing non-pickupable object whose AABB footprint covers reachable cell centres."""

    scene: str
    object_type: str
    object_id: str
    cells_covered: int


def footprint_conflicts(
    scene: Scene,
    max_bottom: float = FLOOR_STANDING_BOTTOM,
) -> tuple[list[FootprintConflict], Counter]:
    """Objects whose footprint strictly contains reachable cell centres.

    Only non-pickupable objects whose AABB bottom is below ``max_bottom`` are checked: small
    objects on counters do not block the agent. The AABB of a rotated or L-shaped object is
    larger than the object, so a conflict suggests (does not prove) that it moved between the
    metadata's and the layout's AI2-THOR versions.

    Returns:
        the conflicts, and a Counter of the objects checked per type.
    """
    centres = np.asarray(scene.reachable, dtype=np.float64) * scene.grid_size  # (N, 2)
    eps = 1e-3
    out, checked = [], Counter()
    for o in scene.objects:
        if o.pickupable or o.aabb_center[1] - o.aabb_size[1] / 2 >= max_bottom:
            continue
        checked[o.type] += 1
        inside = (np.abs(centres[:, 0] - o.aabb_center[0]) < o.aabb_size[0] / 2 - eps) & (
            np.abs(centres[:, 1] - o.aabb_center[2]) < o.aabb_size[2] / 2 - eps
        )
        if inside.any():
            out.append(FootprintConflict(scene.name, o.type, o.id, int(inside.sum())))
    return out, checked


def footprint_summary(scenes: Iterable[Scene]) -> dict:
    """Footprint conflicts per type over scenes (objects checked, objects covering, cells)."""
    conflicts: list[FootprintConflict] = []
    checked: Counter = Counter()
    for s in scenes:
        c, n = footprint_conflicts(s)
        conflicts += c
        checked += n
    per_type = {}
    for t in sorted(checked):
        cs = [c for c in conflicts if c.object_type == t]
        if cs:
            per_type[t] = {
                "checked": checked[t],
                "covering": len(cs),
                "cells": sum(c.cells_covered for c in cs),
            }
    return {
        "objects_checked": sum(checked.values()),
        "objects_covering": len(conflicts),
        "cells_covered": sum(c.cells_covered for c in conflicts),
        "per_type": per_type,
        "worst": [
            {"scene": c.scene, "object_type": c.object_type, "cells": c.cells_covered}
            for c in sorted(conflicts, key=lambda c: -c.cells_covered)[:10]
        ],
    }


def scene_summary(world: World) -> dict:
    """Grid size, eligible categories, and present categories that are never eligible (with why:
    every instance hidden in a closed container, or none visible from the component)."""
    scene = world.scene
    eligible = world.eligible_categories()
    hidden = hidden_instances(scene)
    never = {}
    for t in scene.categories:
        if t in eligible:
            continue
        all_hidden = all(h for o, h in zip(scene.objects, hidden, strict=True) if o.type == t)
        never[t] = "hidden" if all_hidden else "not visible from the component"
    return {
        "scene": scene.name,
        "room_type": scene.room_type,
        "split": scene.split,
        "cells_component": world.graph.n_cells,
        "cells_total": world.graph.n_cells_total,
        "categories_present": len(scene.categories),
        "eligible": list(eligible),
        "never_eligible": never,
    }


def never_eligible_summary(per_scene: Sequence[dict]) -> dict[str, dict[str, int]]:
    """Per category: in how many scenes it is present but never eligible, by reason."""
    out: dict[str, Counter] = defaultdict(Counter)
    for s in per_scene:
        for t, why in s["never_eligible"].items():
            out[t][why] += 1
    return {t: dict(c) for t, c in sorted(out.items())}


def l_distribution(episodes: Sequence[EpisodeSpec], long_trial: int = LONG_TRIAL) -> dict:
    """Histogram of the shortest path L (actions, counting Done), quantiles, share of L >= 5."""
    lengths = np.array([e.shortest_path for e in episodes], dtype=np.int64)
    if len(lengths) == 0:
        return {"episodes": 0}
    values, counts = np.unique(lengths, return_counts=True)
    return {
        "episodes": int(len(lengths)),
        "histogram": {str(int(v)): int(c) for v, c in zip(values, counts, strict=True)},
        "min": int(lengths.min()),
        "median": float(np.median(lengths)),
        "mean": float(lengths.mean()),
        "max": int(lengths.max()),
        "share_long": float((lengths >= long_trial).mean()),
        "share_long_per_room_type": {
            r: float(np.mean([e.shortest_path >= long_trial for e in episodes if e.room_type == r]))
            for r in sorted({e.room_type for e in episodes})
        },
    }
