"""Zone graphs and matched room-type priors for the scenes an agent runs in, built once per
process (priors from training scenes only, cached on disk keyed by the zone settings)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict

import numpy as np

import loat_graph
from loat_graph.graph import FORMAT_VERSION, ZoneGraph, ZoneSettings, build_zone_graph
from loat_graph.graph.prior import build_room_priors, load_priors, match_to_prior, save_priors
from loat_graph.paths import cache_dir
from loat_graph.scenes import load_scenes
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world


class SceneGraphs:
    """``get(scene)`` -> (zone graph, (K, V) room-prior features matched to its zones).

    Args:
        settings: how zone graphs are built (``conf/graph``).
        use_prior: match each scene to its room type's prior (else zeros).
    """

    def __init__(self, settings: ZoneSettings | None = None, use_prior: bool = True,
                 detector: DetectorConfig | None = None) -> None:
        self.settings = settings or ZoneSettings()
        self.use_prior = use_prior
        self.detector = detector
        self._graphs: dict[str, ZoneGraph] = {}
        self._prior_feats: dict[str, np.ndarray] = {}
        self._priors = None

    def graph(self, scene: str) -> ZoneGraph:
        g = self._graphs.get(scene)
        if g is None:
            s = self.settings
            g = build_zone_graph(load_world(scene, self.detector), s.n_zones, s.map_prior,
                                 s.method, s.seed, s.categories, s.obs_weight)
            self._graphs[scene] = g
        return g

    def priors(self) -> dict:
        if self._priors is None:
            key = hashlib.sha256(json.dumps([asdict(self.settings), repr(self.detector),
                                             FORMAT_VERSION, loat_graph.__version__],
                                            sort_keys=True, default=str).encode()).hexdigest()[:12]
            path = cache_dir() / "priors" / f"priors-{key}.json"
            try:
                self._priors = load_priors(path)
            except (FileNotFoundError, ValueError):
                graphs = [self.graph(s.name) for s in load_scenes(split="train")]
                self._priors = build_room_priors(graphs)
                save_priors(self._priors, path)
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
