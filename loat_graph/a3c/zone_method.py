"""The zone-subgoal method: ``ZonePolicy`` over zone graphs, walked by the grid controller."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import replace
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
from loat_graph.suites import load_suite


def run_tables(cfg: RunConfig, worlds: Sequence, target_prior: str | None = None) -> ZoneTables:
    """The batched zone tables of ``worlds`` with a run's zone graphs, prior and walk goals
    (``cfg.graph``, ``use_prior``, ``target_prior``, ``walk_goal``): the inputs its checkpoint
    reads, as ``load_agent``'s agent builds them, for analyses of a checkpoint
    (``scripts/failure_modes.py``, ``scripts/locate_auc.py``). ``target_prior`` overrides the
    run's (the potential model reads the room prior on the same zones)."""
    prior = cfg.target_prior if target_prior is None else target_prior
    graphs = SceneGraphs(cfg.graph, use_prior=cfg.use_prior, target_prior=prior)
    return ZoneTables(list(worlds), graphs, walk_goal=cfg.walk_goal)


class ZoneMethod:
    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.graphs = SceneGraphs(cfg.graph, use_prior=cfg.use_prior, target_prior=cfg.target_prior)

    def prepare(self, worlds: Sequence, episodes: Sequence[EpisodeSpec]) -> None:
        for w in worlds:
            self.graphs.get(w.scene.name)
        for ep in episodes:
            self.graphs.get(ep.scene)
        self.tables = None
        if isinstance(self.cfg.algo, A2CConfig) or episodes:
            names = {w.scene.name for w in worlds}
            extra = sorted({ep.scene for ep in episodes} - names)
            det = self.cfg.detector  # the val scenes meet the run's detector too
            # the walks tabled per target: the suite's training targets and the val episodes'
            targets = {*load_suite(self.cfg.suite).seen, *(ep.target for ep in episodes)}
            self.tables = ZoneTables(
                [*worlds, *(load_world(n, det) for n in extra)],
                self.graphs,
                variants=self.variant_graphs(),
                variant_scenes=names,
                walk_goal=self.cfg.walk_goal,
                targets=targets,
            )

    def variant_graphs(self) -> list[SceneGraphs]:
        """The ``zone_variants`` - 1 other zone graphs of the training rooms: the run's zone
        settings clustered with the seeds ``zones.seed + 1``, ..."""
        g = self.cfg.graph
        return [
            SceneGraphs(
                replace(g, seed=g.seed + j),
                use_prior=self.cfg.use_prior,
                target_prior=self.cfg.target_prior,
            )
            for j in range(1, self.cfg.zone_variants)
        ]

    def evaluate_batched(
        self, model: ZonePolicy, episodes: Sequence[EpisodeSpec], n: int = 128, seed: int = 0
    ) -> list[EpisodeResult]:
        """Greedy outcomes of ``model`` on ``episodes`` with the batched zone env under the
        run's detector (``cfg.detector``), each episode's noise keyed by ``episode_seed(seed,
        id)``: the same as ``loat-eval``'s for ``make_agent``'s agent with that detector and
        seed, episode by episode (``tests/a3c/test_sync.py``, ``tests/eval/
        test_vec_detector.py``). Validation during training calls it with seed 0, so every
        validation of a run meets the same noise (paired across checkpoints)."""
        if self.tables is None or self.cfg.look_around:
            agent = self.make_agent(model, deterministic=True)
            det = self.cfg.detector
            return run_episodes(agent, episodes, seed, det, progress=False)
        return evaluate_vec(model, self.tables, episodes, n, seed=seed)

    def make_sync_task(self, sampler: EpisodeSampler, seed: int):  # noqa: ANN201 - a ZoneTask
        """The batched environment of the synchronous trainers (``loat_graph.a3c.sync``)."""
        from loat_graph.a3c.sync import ZoneTask

        a = self.cfg.algo
        return ZoneTask(
            self.tables,
            sampler,
            a.envs_per_worker,
            a.gamma,
            seed,
            self.cfg.map_dropout,
            locate_labels=a.aux_coef > 0,
            zone_variants=self.cfg.zone_variants,
            progress_reward=self.cfg.progress_reward,
        )

    def build_model(self) -> ZonePolicy:
        return build_policy(self.cfg.policy)

    def architecture(self, model: ZonePolicy) -> dict[str, Any]:
        return {
            "layout": LAYOUT,
            "affinity": model.affinity_mode,
            "hidden": model.hidden_dim,
            "key_dim": model.experiential.key_dim if model.experiential is not None else 64,
            "gnn_layers": len(model.gnn),
            **({"zone_memory": True} if model.zone_memory else {}),  # absent: the older inputs
            **({"locate_head": True} if model.locate is not None else {}),
            **({"fresh_first": True} if model.fresh_first else {}),
            **({"rule_prior": model.rule_prior} if model.rule_prior > 0 else {}),
            **({"target_blind": True} if model.target_blind else {}),
            **({"prior_relative": True} if model.prior_relative else {}),
        }

    def make_worker(self, rank: int, model: ZonePolicy, sampler: EpisodeSampler) -> A3CWorker:
        return A3CWorker(rank, self.cfg, model, sampler, self.graphs)

    def make_agent(self, model: ZonePolicy, deterministic: bool = True) -> PolicyAgent:
        agent = PolicyAgent(
            copy.deepcopy(model),
            self.graphs,
            deterministic=deterministic,
            look_around=self.cfg.look_around,
        )
        agent.walk_goal = self.cfg.walk_goal
        return agent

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
            zone_memory=arch.get("zone_memory", False),
            locate_head=arch.get("locate_head", False),
            fresh_first=arch.get("fresh_first", False),
            rule_prior=arch.get("rule_prior", 0.0),
            target_blind=arch.get("target_blind", False),
            prior_relative=arch.get("prior_relative", False),
        )
        model.load_state_dict(state)
        return model
