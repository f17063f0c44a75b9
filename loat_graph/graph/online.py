"""The zone graph an agent sees during an episode: the offline graph updated by its detections."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loat_graph.graph.zones import ZoneGraph
from loat_graph.sim.grid import HORIZONS, N_HEADINGS, POSES_PER_CELL

#: Reports of a category within this many metres are one place.
_SAME_PLACE_M = 0.75


@dataclass(eq=False)
class _Place:
    """Where a category was reported during the episode (credibility bookkeeping)."""

    category: int
    x: float
    z: float
    zones: set[int]
    horizons: set[int]
    misses: int = 0


class OnlineZoneGraph:
    """Per-episode copy of a :class:`ZoneGraph`, updated as the agent detects objects (HOZ).

    At every step the zone :math:`k` of the agent's pose moves towards what the detector reports:

    .. math:: f_k \\leftarrow \\alpha\\, o_t + (1 - \\alpha)\\, f_k

    with :math:`o_t` the full detection vector (during an episode the agent sees everything its
    detector reports, whatever the map prior recorded offline). A category detected for the first
    time in the episode is marked ``seen``; if the offline graph has no zone for it, it is attached
    to the zone where it was first detected. The offline graph is never mutated; :meth:`reset`
    starts a new episode.

    Credibility (SG-Nav's re-perception, off by default): with ``forget_after`` = n > 0, every
    report is kept as a *place* (its estimated position, the zones it was credited to, the
    horizons it was seen at). A later view that covers the place (within ``0.8 * view_range``
    and ``0.8 * hfov / 2`` of the heading, at a horizon the place was reported from) and does
    not report the category is a miss; after n consecutive misses the place is dropped, and a
    category with no place left is forgotten: no longer ``seen`` nor attached, its column back
    to the offline graph's value in the zones its dropped places were credited to.

    Args:
        graph: the offline zone graph.
        alpha: weight of the new observation, in [0, 1] (default 0.5).
        forget_after: consecutive misses that forget a report (default 0: never).
        view_range, hfov: the detector's range in metres and horizontal field of view in
            degrees (defaults 1.5 and 90, the protocol's).

    Shapes: features (K, V) float32; seen (V,) bool; visited (K,) bool.
    """

    def __init__(
        self,
        graph: ZoneGraph,
        alpha: float = 0.5,
        forget_after: int = 0,
        view_range: float = 1.5,
        hfov: float = 90.0,
    ) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"OnlineZoneGraph: alpha={alpha} must be in [0, 1]")
        if int(forget_after) != forget_after or forget_after < 0:
            raise ValueError(
                f"OnlineZoneGraph: forget_after={forget_after!r} must be an integer >= 0"
            )
        self.graph = graph
        self.alpha = float(alpha)
        self.forget_after = int(forget_after)
        self.view_range, self.hfov = float(view_range), float(hfov)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: features back to the offline graph, nothing seen or visited."""
        self._features = np.array(self.graph.features, dtype=np.float32)  # a writable copy
        self.seen = np.zeros(len(self.graph.vocab), dtype=bool)
        self.visited = np.zeros(self.graph.n_zones, dtype=bool)
        self._attached: dict[str, int] = {}
        self._places: list[_Place] = []
        self.forgotten: list[str] = []  # categories forgotten in this episode, in order

    def update(
        self, pose_id: int, detected: np.ndarray, positions: np.ndarray | None = None
    ) -> int:
        """Apply one step's detections at ``pose_id``; returns the agent's zone.

        ``positions`` (the reports' estimated (x, z), NaN where none) are needed with
        ``forget_after`` > 0 and unused otherwise.

        Shapes: detected (V,) bool over ``graph.vocab``; positions (V, 2) float.
        """
        if not 0 <= int(pose_id) < self.graph.n_poses:
            raise ValueError(
                f"OnlineZoneGraph({self.graph.scene}): pose id {pose_id} outside "
                f"[0, {self.graph.n_poses}); was the graph built for this scene?"
            )
        detected = np.asarray(detected)
        if detected.shape != self.seen.shape:
            raise ValueError(
                f"OnlineZoneGraph({self.graph.scene}): detections have shape "
                f"{detected.shape}, expected {self.seen.shape} over the graph's "
                "vocabulary"
            )
        detected = detected.astype(bool)
        zone = self.graph.zone_of(int(pose_id))
        obs = detected.astype(np.float32)
        self._features[zone] = self.alpha * obs + (1.0 - self.alpha) * self._features[zone]
        self.visited[zone] = True
        for c in np.flatnonzero(detected & ~self.seen):
            name = self.graph.vocab[c]
            if name not in self.graph.object_zone:
                self._attached[name] = zone
        self.seen |= detected
        if self.forget_after:
            if positions is None:
                raise ValueError(
                    f"OnlineZoneGraph({self.graph.scene}): forget_after="
                    f"{self.forget_after} needs the reports' positions"
                )
            positions = np.asarray(positions, dtype=np.float64)
            if positions.shape != (len(self.seen), 2):
                raise ValueError(
                    f"OnlineZoneGraph({self.graph.scene}): positions have shape "
                    f"{positions.shape}, expected ({len(self.seen)}, 2)"
                )
            self._credibility(int(pose_id), zone, detected, positions)
        return zone

    def _view(self, pose_id: int) -> tuple[float, float, float, int]:
        cell, rest = divmod(pose_id, POSES_PER_CELL)
        heading, hor = divmod(rest, len(HORIZONS))
        x, z = self.graph.cells[cell] * self.graph.grid_size
        return float(x), float(z), heading * 360.0 / N_HEADINGS, hor

    def _covers(self, pose_id: int, place: _Place) -> bool:
        """Whether the view of ``pose_id`` should see ``place`` (well inside range and field of
        view, at a horizon it was reported from)."""
        x, z, heading, hor = self._view(pose_id)
        dx, dz = place.x - x, place.z - z
        if hor not in place.horizons or np.hypot(dx, dz) > 0.8 * self.view_range:
            return False
        bearing = np.degrees(np.arctan2(dx, dz))  # 0 faces +z, 90 faces +x
        return abs((bearing - heading + 180.0) % 360.0 - 180.0) <= 0.8 * self.hfov / 2

    def _credibility(
        self, pose_id: int, zone: int, detected: np.ndarray, positions: np.ndarray
    ) -> None:
        hor = self._view(pose_id)[3]
        dropped: list[_Place] = []
        for place in self._places:
            if detected[place.category] or not self._covers(pose_id, place):
                continue
            place.misses += 1
            if place.misses >= self.forget_after:
                dropped.append(place)
        for c in np.flatnonzero(detected):
            x, z = positions[c]
            if not (np.isfinite(x) and np.isfinite(z)):
                continue
            near = [
                p
                for p in self._places
                if p.category == c and np.hypot(p.x - x, p.z - z) <= _SAME_PLACE_M
            ]
            if near:
                place = near[0]
                place.misses = 0
                place.zones.add(zone)
                place.horizons.add(hor)
            else:
                self._places.append(_Place(int(c), float(x), float(z), {zone}, {hor}))
        if not dropped:
            return
        self._places = [p for p in self._places if p not in dropped]
        for c in sorted({p.category for p in dropped}):
            kept = [p for p in self._places if p.category == c]
            zones = set().union(*(p.zones for p in dropped if p.category == c))
            zones -= set().union(*(p.zones for p in kept)) if kept else set()
            for z in zones:
                self._features[z, c] = self.graph.features[z, c]
            if not kept:
                name = self.graph.vocab[c]
                self.seen[c] = False
                self._attached.pop(name, None)
                self.forgotten.append(name)

    @property
    def features(self) -> np.ndarray:
        """(K, V) float32 current zone features (a copy: later updates do not change it)."""
        return self._features.copy()

    @property
    def object_zone(self) -> dict[str, int]:
        """Offline attachments plus categories first detected in this episode."""
        return {**self.graph.object_zone, **self._attached}

    @property
    def attached(self) -> dict[str, int]:
        """Only the categories attached during this episode."""
        return dict(self._attached)
