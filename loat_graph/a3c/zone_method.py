"""The zone-subgoal method: ``ZonePolicy`` over zone graphs, walked by the grid controller."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.worker import A3CWorker
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.build import build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.model import ZonePolicy


class ZoneMethod:
    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.graphs = SceneGraphs(cfg.graph, use_prior=cfg.use_prior)

    def prepare(self, worlds: Sequence, episodes: Sequence[EpisodeSpec]) -> None:
        for w in worlds:
            self.graphs.get(w.scene.name)
        for ep in episodes:
            self.graphs.get(ep.scene)

    def build_model(self) -> ZonePolicy:
        return build_policy(self.cfg.policy)

    def architecture(self, model: ZonePolicy) -> dict[str, Any]:
        return {"affinity": model.affinity_mode, "hidden": model.hidden_dim,
                "key_dim": model.experiential.key_dim if model.experiential is not None else 64,
                "gnn_layers": len(model.gnn)}

    def make_worker(self, rank: int, model: ZonePolicy, sampler: EpisodeSampler) -> A3CWorker:
        return A3CWorker(rank, self.cfg, model, sampler, self.graphs)

    def make_agent(self, model: ZonePolicy, deterministic: bool = True) -> PolicyAgent:
        return PolicyAgent(copy.deepcopy(model), self.graphs, deterministic=deterministic,
                           look_around=self.cfg.look_around)

    @staticmethod
    def model_from_checkpoint(doc: dict[str, Any]) -> ZonePolicy:
        state, arch = doc["model"], doc["architecture"]
        model = ZonePolicy(state["embeddings"], state["relevance"], affinity=arch["affinity"],
                           hidden=arch["hidden"], key_dim=arch["key_dim"],
                           gnn_layers=arch["gnn_layers"])
        model.load_state_dict(state)
        return model
