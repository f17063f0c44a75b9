"""The low-level learned baselines as a trainer method: SAVN's non-adaptive A3C
(``lowlevel.subgoal=false``) and HOZ's own design with the prior-graph sub-goal zone (``true``)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import torch

from loat_graph.a3c.config import RunConfig
from loat_graph.affinity import CachedEncoder
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.lowlevel.agent import LowLevelAgent
from loat_graph.lowlevel.model import LowLevelPolicy
from loat_graph.lowlevel.subgoal import SubgoalPlanners
from loat_graph.lowlevel.worker import LowLevelWorker
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import vocabulary


class LowLevelMethod:
    """Chosen by ``method: loat_graph.lowlevel.method.LowLevelMethod`` (``conf/method/lowlevel``);
    settings in ``RunConfig.lowlevel``; text embeddings from ``RunConfig.policy.text_model``."""

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.planners: SubgoalPlanners | None = None
        if cfg.lowlevel.subgoal:
            if not cfg.use_prior:
                raise ValueError(
                    "lowlevel.subgoal=true needs use_prior=true: HOZ's sub-goal is "
                    "planned on the room-type prior graph"
                )
            self.planners = SubgoalPlanners(SceneGraphs(cfg.graph, use_prior=True))

    def prepare(self, worlds: Sequence, episodes: Sequence[EpisodeSpec]) -> None:
        if self.planners is None:
            return
        for w in worlds:
            self.planners.get(w.scene.name)
        for ep in episodes:
            self.planners.get(ep.scene)

    def build_model(self) -> LowLevelPolicy:
        emb = CachedEncoder(self.cfg.policy.text_model).embed(list(vocabulary()))
        return LowLevelPolicy(
            torch.from_numpy(emb),
            hidden=self.cfg.lowlevel.hidden,
            subgoal=self.cfg.lowlevel.subgoal,
        )

    def architecture(self, model: LowLevelPolicy) -> dict[str, Any]:
        return {"hidden": model.hidden_dim, "subgoal": model.subgoal, "embed": model.embed_dim}

    def make_worker(
        self,
        rank: int,
        model: LowLevelPolicy,
        sampler: EpisodeSampler,
    ) -> LowLevelWorker:
        return LowLevelWorker(rank, self.cfg, model, sampler, self.planners)

    def make_agent(self, model: LowLevelPolicy, deterministic: bool = True) -> LowLevelAgent:
        return LowLevelAgent(copy.deepcopy(model), self.planners, deterministic=deterministic)

    @staticmethod
    def model_from_checkpoint(doc: dict[str, Any]) -> LowLevelPolicy:
        state, arch = doc["model"], doc["architecture"]
        model = LowLevelPolicy(
            state["embeddings"], hidden=arch["hidden"], subgoal=arch["subgoal"], embed=arch["embed"]
        )
        model.load_state_dict(state)
        return model
