"""The zone graph an agent sees during an episode: the offline graph updated by its detections."""

from __future__ import annotations

import numpy as np

from loat_graph.graph.zones import ZoneGraph


class OnlineZoneGraph:
    """Per-episode copy of a :class:`ZoneGraph`, updated as the agent detects objects (HOZ).

    At every step the zone :math:`k` of the agent's pose moves towards what the detector reports:

    .. math:: f_k \\leftarrow \\alpha\\, o_t + (1 - \\alpha)\\, f_k

    with :math:`o_t` the full detection vector (during an episode the agent sees everything its
    detector reports, whatever the map prior recorded offline). A category detected for the first
    time in the episode is marked ``seen``; if the offline graph has no zone for it, it is attached
    to the zone where it was first detected. The offline graph is never mutated; :meth:`reset`
    starts a new episode.

    Args:
        graph: the offline zone graph.
        alpha: weight of the new observation, in [0, 1] (default 0.5).

    Shapes: features (K, V) float32; seen (V,) bool; visited (K,) bool.
    """

    def __init__(self, graph: ZoneGraph, alpha: float = 0.5) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"OnlineZoneGraph: alpha={alpha} must be in [0, 1]")
        self.graph = graph
        self.alpha = float(alpha)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: features back to the offline graph, nothing seen or visited."""
        self._features = np.array(self.graph.features, dtype=np.float32)  # a writable copy
        self.seen = np.zeros(len(self.graph.vocab), dtype=bool)
        self.visited = np.zeros(self.graph.n_zones, dtype=bool)
        self._attached: dict[str, int] = {}

    def update(self, pose_id: int, detected: np.ndarray) -> int:
        """Apply one step's detections at ``pose_id``; returns the agent's zone.

        Shapes: detected (V,) bool over ``graph.vocab``.
        """
        if not 0 <= int(pose_id) < self.graph.n_poses:
            raise ValueError(f"OnlineZoneGraph({self.graph.scene}): pose id {pose_id} outside "
                             f"[0, {self.graph.n_poses}); was the graph built for this scene?")
        detected = np.asarray(detected)
        if detected.shape != self.seen.shape:
            raise ValueError(f"OnlineZoneGraph({self.graph.scene}): detections have shape "
                             f"{detected.shape}, expected {self.seen.shape} over the graph's "
                             "vocabulary")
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
        return zone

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
