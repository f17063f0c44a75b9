"""The zone-subgoal method: ``ZonePolicy`` over zone graphs, walked by the grid controller."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

from loat_graph.a3c.config import A2CConfig, RunConfig
from loat_graph.a3c.worker import A3CWorker
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.eval.evaluate import run_episodes
from loat_graph.metrics import EpisodeResult
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.build import build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.model import LAYOUT, ZonePolicy
from loat_graph.policy.vec_zone_env import ZoneTables, evaluate_vec
from loat_graph.sim.world import load_world


class ZoneMethod:
    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.graphs = SceneGraphs(cfg.graph, use_prior=cfg.use_prior)

    def prepare(self, worlds: Sequence, episodes: Sequence[EpisodeSpec]) -> None:
        for w in worlds:
            self.graphs.get(w.scene.name)
        for ep in episodes:
            self.graphs.get(ep.scene)
        self.tables = None
        if isinstance(self.cfg.algo, A2CConfig) or episodes:
            names = {w.scene.name for w in worlds}
            extra = sorted({ep.scene for ep in episodes} - names)
            self.tables = ZoneTables([*worlds, *(load_world(n) for n in extra)], self.graphs)

    def evaluate_batched(
        self, model: ZonePolicy, episodes: Sequence[EpisodeSpec], n: int = 128
    ) -> list[EpisodeResult]:
        """Greedy outcomes of ``model`` on ``episodes`` with the batched zone env (the same as
        ``make_agent``'s, episode by episode; ``tests/a3c/test_sync.py``)."""
        if self.tables is None or self.cfg.look_around:
            agent = self.make_agent(model, deterministic=True)
            return run_episodes(agent, episodes, progress=False)
        return evaluate_vec(model, self.tables, episodes, n)

    def build_model(self) -> ZonePolicy:
        return build_policy(self.cfg.policy)

    def architecture(self, model: ZonePolicy) -> dict[str, Any]:
        return {
            "layout": LAYOUT,
            "affinity": model.affinity_mode,
            "hidden": model.hidden_dim,
            "key_dim": model.experiential.key_dim if model.experiential is not None else 64,
            "gnn_layers": len(model.gnn),
        }

    def make_worker(self, rank: int, model: ZonePolicy, sampler: EpisodeSampler) -> A3CWorker:
        return A3CWorker(rank, self.cfg, model, sampler, self.graphs)

    def make_agent(self, model: ZonePolicy, deterministic: bool = True) -> PolicyAgent:
        return PolicyAgent(
            copy.deepcopy(model),
            self.graphs,
            deterministic=deterministic,
            look_around=self.cfg.look_around,
        )

    @staticmethod
    def model_from_checkpoint(doc: dict[str, Any]) -> ZonePolicy:
        state, arch = doc["model"], doc["architecture"]
        if arch.get("layout", 1) != LAYOUT:
            raise ValueError(
                f"a checkpoint of the old zone-policy layout {arch.get('layout', 1)} "
                f"(this package builds layout {LAYOUT}); retrain it with this version"
            )
        model = ZonePolicy(
            state["embeddings"],
            state["relevance"],
            affinity=arch["affinity"],
            hidden=arch["hidden"],
            key_dim=arch["key_dim"],
            gnn_layers=arch["gnn_layers"],
        )
        model.load_state_dict(state)
        return model
