"""The synchronous trainers' options against over-fitting the training scenes: the learning rate
annealed linearly over the budget (continued by a resumed run), decoupled weight decay and the
map-prior dropout of training episodes (validation and evaluation keep the whole map)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loat_graph.a3c import sync
from loat_graph.a3c.config import A2CConfig, A3CConfig, PPOConfig, RunConfig
from loat_graph.episodes import EpisodeSampler
from loat_graph.paths import data_dir
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables
from loat_graph.sim.world import load_world

SCENES = ("FloorPlan1", "FloorPlan201")
TARGETS = ("Fridge", "Microwave", "Television", "Laptop", "Sofa", "Mug")


@pytest.fixture(scope="module")
def small_set():
    worlds = [load_world(n) for n in SCENES]
    tables = ZoneTables(worlds, SceneGraphs())
    targets = tuple(t for t in TARGETS if any(t in w.eligible_categories() for w in worlds))
    return worlds, tables, targets


def _trainer(small_set, algo: A2CConfig, start: int = 0, map_dropout: float = 0.0):
    worlds, tables, targets = small_set
    torch.manual_seed(0)
    model = build_policy(PolicyConfig(affinity="none"))
    cfg = RunConfig(seed=0, algo=algo, map_dropout=map_dropout)
    opt = torch.optim.Adam(model.parameters(), lr=algo.lr, eps=1e-5)
    sampler = EpisodeSampler(worlds, targets, 0)
    n = algo.envs_per_worker

    def make(s):
        return sync.ZoneTask(tables, sampler, n, algo.gamma, s, cfg.map_dropout)

    return sync.SyncTrainer(cfg, model, opt, make, start_decisions=start)


@pytest.mark.parametrize("cls", [A2CConfig, PPOConfig])
def test_anneal_lr_is_linear_over_the_budget_and_continues_on_resume(small_set, cls):
    kw = {"minibatches": 2} if cls is PPOConfig else {}
    algo = cls(backend="single", workers=1, envs_per_worker=8, rollout=4, total_decisions=320, **kw)
    batch = 8 * 4
    lrs = []
    t = _trainer(small_set, cls(**{**algo.__dict__, "anneal_lr": True}))
    for _ in range(3):
        t.update(t.rollout())
        lrs.append(t.opt.param_groups[0]["lr"])
    # the lr of update u is set before it from the decisions before it: lr * (1 - u*batch/total)
    assert lrs == pytest.approx([algo.lr * (1 - u * batch / 320) for u in range(3)])
    resumed = _trainer(small_set, cls(**{**algo.__dict__, "anneal_lr": True}), start=160)
    resumed.update(resumed.rollout())
    assert resumed.opt.param_groups[0]["lr"] == pytest.approx(algo.lr * 0.5)
    fixed = _trainer(small_set, algo)
    for _ in range(3):
        fixed.update(fixed.rollout())
    assert fixed.opt.param_groups[0]["lr"] == algo.lr  # off by default


@pytest.mark.parametrize("decay", [0.0, 0.5])
def test_weight_decay_is_decoupled_and_off_by_default(decay):
    """With zero gradients Adam moves nothing; decoupled decay shrinks every weight by
    lr * weight_decay per step (AdamW), whatever the gradient's scale."""
    from loat_graph.a3c.trainer import sync_optimizer

    torch.manual_seed(0)
    model = build_policy(PolicyConfig(affinity="none"))
    algo = PPOConfig(weight_decay=decay, lr=0.01)
    opt = sync_optimizer(model, algo)
    before = [p.detach().clone() for p in model.parameters() if p.requires_grad]
    for p in model.parameters():
        p.grad = torch.zeros_like(p)
    opt.step()
    after = [p.detach() for p in model.parameters() if p.requires_grad]
    for b, a in zip(before, after, strict=True):
        assert torch.allclose(a, b * (1 - 0.01 * decay), atol=1e-7)
    assert PPOConfig().weight_decay == 0.0


def test_map_dropout_hides_categories_of_training_episodes_only(small_set):
    worlds, tables, targets = small_set
    sampler = EpisodeSampler(worlds, targets, 0)
    recorded = (tables.features0 > 0).any(1)  # (S, V) categories each scene's map records

    plain, dropped = VecZoneEnv(tables, 64), VecZoneEnv(tables, 64)
    sync.TrainingEpisodes(sampler, 5).fill(plain, np.arange(64))
    sync.TrainingEpisodes(sampler, 5, map_dropout=0.0).fill(dropped, np.arange(64))
    assert np.array_equal(plain.feats, dropped.feats)  # p = 0 keeps the stream and the map

    dropped = VecZoneEnv(tables, 64)
    sync.TrainingEpisodes(sampler, 5, map_dropout=0.5).fill(dropped, np.arange(64))
    shown = (dropped.feats > 0).any(1)  # (N, V) after the start pose's own detections
    seen_at_start = dropped.seen
    rec = recorded[dropped.scene]
    hidden = rec & ~shown
    assert not (hidden & seen_at_start).any()  # the detector still reports hidden categories
    share = hidden.sum() / rec.sum()
    assert 0.3 < share < 0.6, share  # about p of the recorded categories, less the seen ones
    assert not (shown & ~rec & ~seen_at_start).any()  # nothing new appears in the map


def test_map_dropout_is_refused_where_it_does_nothing():
    with pytest.raises(ValueError, match=r"map_dropout: must be in \[0, 1\)"):
        RunConfig(algo=PPOConfig(), map_dropout=1.0)
    with pytest.raises(ValueError, match="map_dropout: is an augmentation"):
        RunConfig(algo=A3CConfig(), map_dropout=0.2)
    with pytest.raises(ValueError, match="map_dropout: is an augmentation"):
        RunConfig(algo=PPOConfig(), method="lowlevel", map_dropout=0.2)
    assert RunConfig(algo=PPOConfig(), map_dropout=0.2).map_dropout == 0.2


def test_zone_memory_checkpoint_round_trip(tmp_path):
    from dataclasses import replace

    from loat_graph.a3c import trainer
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.checkpoint import read_checkpoint
    from tests.a3c.test_sync import _small

    algo = PPOConfig(
        backend="single",
        workers=1,
        envs_per_worker=8,
        rollout=4,
        minibatches=2,
        total_decisions=300,
    )
    s = replace(_small(tmp_path, algo), policy=PolicyConfig(zone_memory=True))
    trainer.train(s)
    doc = read_checkpoint(tmp_path / "run" / "best.pt")
    assert doc["architecture"]["zone_memory"] is True
    model = ZoneMethod.model_from_checkpoint(doc)
    assert model.zone_memory and model.n_scalars == 7
    plain = read_checkpoint(data_dir() / "checkpoints" / "hoz.pt")  # released: no such key
    assert "zone_memory" not in plain["architecture"]
    assert not ZoneMethod.model_from_checkpoint(plain).zone_memory
