"""The low-level learned baselines as a trainer method: SAVN's non-adaptive actor-critic
(``lowlevel.subgoal=false``) and HOZ's own design with the prior-graph sub-goal zone (``true``),
trained with A2C/PPO over ``BatchGridNav`` (``make_sync_task``) or with A3C (``make_worker``)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import torch

from loat_graph.a3c.config import A2CConfig, RunConfig
from loat_graph.affinity import CachedEncoder
from loat_graph.episodes import EpisodeSampler, EpisodeSpec
from loat_graph.eval.evaluate import run_episodes
from loat_graph.lowlevel.agent import LowLevelAgent
from loat_graph.lowlevel.model import LowLevelPolicy
from loat_graph.lowlevel.subgoal import SubgoalPlanners
from loat_graph.lowlevel.vec import LowLevelTask, evaluate_vec
from loat_graph.lowlevel.worker import LowLevelWorker
from loat_graph.metrics import EpisodeResult
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import vocabulary


class LowLevelMethod:
    """Chosen by ``method: loat_graph.lowlevel.method.LowLevelMethod`` (``conf/method/lowlevel``);
    settings in ``RunConfig.lowlevel``; text embeddings from ``RunConfig.policy.text_model``."""

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        detector = getattr(cfg, "detector", None)
        if isinstance(cfg.algo, A2CConfig) and detector is not None and detector.noisy:
            raise ValueError(
                f"detector noise needs algo=a3c for the low-level baselines: algo="
                f"{cfg.algo.name} steps BatchGridNav, which has the exact detector only"
            )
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

    def make_sync_task(self, sampler: EpisodeSampler, seed: int) -> LowLevelTask:
        """The batched environment of the synchronous trainers (A2C, PPO): ``BatchGridNav``
        over the sampler's (scene, target) pairs, its episodes drawn with ``seed``."""
        a = self.cfg.algo
        return LowLevelTask.from_sampler(sampler, a.envs_per_worker, a.gamma, seed, self.planners)

    def evaluate_batched(
        self, model: LowLevelPolicy, episodes: Sequence[EpisodeSpec], n: int = 128, seed: int = 0
    ) -> list[EpisodeResult]:
        """Greedy outcomes of ``model`` on ``episodes`` with ``BatchGridNav`` (the same as
        ``make_agent``'s, episode by episode; ``tests/lowlevel/test_vec.py``). BatchGridNav has
        the exact detector only: under a noisy ``cfg.detector`` (an A3C run) the agent runs
        episode by episode, its noise keyed by ``episode_seed(seed, id)`` as ``loat-eval``'s."""
        detector = getattr(self.cfg, "detector", None)
        if detector is not None and detector.noisy:
            agent = self.make_agent(model, deterministic=True)
            return run_episodes(agent, episodes, seed, detector, progress=False)
        return evaluate_vec(model, episodes, self.planners, n)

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
