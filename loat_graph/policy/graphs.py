"""Zone graphs and matched room-type priors for the scenes an agent runs in, built once per
process (priors from training scenes only, cached on disk keyed by a digest of their inputs)."""

from __future__ import annotations

import logging

import numpy as np

from loat_graph.graph import ZoneGraph, ZoneSettings, build_zone_graph
from loat_graph.graph.prior import (
    build_room_priors,
    load_priors,
    match_to_prior,
    priors_cache_key,
    save_priors,
)
from loat_graph.paths import cache_dir
from loat_graph.scenes import load_scenes, vocabulary
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world

log = logging.getLogger(__name__)


class SceneGraphs:
    """``get(scene)`` -> (zone graph, (K, V) room-prior features matched to its zones).

    Args:
        settings: how zone graphs are built (``conf/graph``).
        use_prior: match each scene to its room type's prior (else zeros).
    """

    def __init__(
        self,
        settings: ZoneSettings | None = None,
        use_prior: bool = True,
        detector: DetectorConfig | None = None,
    ) -> None:
        self.settings = settings or ZoneSettings()
        self.use_prior = use_prior
        self.detector = detector
        self._graphs: dict[str, ZoneGraph] = {}
        self._prior_feats: dict[str, np.ndarray] = {}
        self._priors = None

    def graph(self, scene: str) -> ZoneGraph:
        g = self._graphs.get(scene)
        if g is None:
            world = load_world(scene, self.detector)
            g = build_zone_graph(world.scene, world, self.settings)
            self._graphs[scene] = g
        return g

    def priors(self) -> dict:
        """Room-type priors of the training scenes, from the disk cache when it was built from the
        same inputs (:func:`~loat_graph.graph.prior.priors_cache_key`: the training scenes'
        records, vocabulary, zone settings, detector, formats); a stale, unreadable or damaged
        cache file is rebuilt with one warning."""
        if self._priors is None:
            train = load_scenes(split="train")
            key = priors_cache_key(
                train, vocabulary(), self.settings, self.detector or DetectorConfig()
            )
            path = cache_dir() / "priors" / f"priors-{key[:16]}.json"
            try:
                self._priors = load_priors(path, key=key, n_zones=self.settings.n_zones)
                rooms = {s.room_type for s in train}
                if set(self._priors) != rooms:
                    raise ValueError(
                        f"{path}: priors for {sorted(self._priors)}, the training "
                        f"scenes have {sorted(rooms)}"
                    )
            except FileNotFoundError:
                self._priors = None
            except ValueError as exc:
                log.warning(
                    "priors cache %s is stale or damaged (%s); rebuilding it",
                    path,
                    str(exc).removeprefix(f"{path}: "),
                )
                self._priors = None
            if self._priors is None:
                graphs = [self.graph(s.name) for s in train]
                self._priors = build_room_priors(graphs)
                save_priors(self._priors, path, key=key)
        return self._priors

    def get(self, scene: str) -> tuple[ZoneGraph, np.ndarray]:
        g = self.graph(scene)
        if scene not in self._prior_feats:
            if self.use_prior:
                prior = self.priors()[g.room_type]
                feats = prior.features[match_to_prior(g, prior)].astype(np.float32)
            else:
                feats = np.zeros_like(g.features)
            self._prior_feats[scene] = feats
        return g, self._prior_feats[scene]
