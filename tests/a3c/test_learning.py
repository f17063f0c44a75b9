"""Learning evidence that can fail: a short A2C run on a fixed small set of training scenes beats
the untrained policy of the same seed on fixed episodes of those scenes, and the same run with
the policy-gradient sign flipped does not.

The margin (+0.05 SPL) is stated against the untrained policy, not against random actions: a
zone policy that learns nothing already scores about 0.4 SPL here, since the controller walks
to zones and stops when it sees the target.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loat_graph.a3c import sync
from loat_graph.a3c.config import A2CConfig, RunConfig
from loat_graph.a3c.returns import policy_value_loss
from loat_graph.episodes import EpisodeSampler, generate_episodes
from loat_graph.metrics import summarize
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import ZoneTables, evaluate_vec
from loat_graph.sim.world import load_world

SCENES = (
    "FloorPlan1",
    "FloorPlan2",
    "FloorPlan3",
    "FloorPlan201",
    "FloorPlan202",
    "FloorPlan301",
    "FloorPlan302",
    "FloorPlan401",
    "FloorPlan402",
)
TARGETS = (
    "Fridge",
    "Microwave",
    "Toaster",
    "Sink",
    "Television",
    "Laptop",
    "Pillow",
    "Bed",
    "Toilet",
    "Towel",
    "Mirror",
    "SoapBottle",
    "Book",
    "Vase",
    "Lamp",
    "Sofa",
    "Chair",
    "GarbageCan",
    "CoffeeMachine",
    "Mug",
)
MARGIN = 0.05
UPDATES = 120


@pytest.fixture(scope="module")
def world_set():
    worlds = [load_world(n) for n in SCENES]
    graphs = SceneGraphs()
    tables = ZoneTables(worlds, graphs)
    targets = tuple(t for t in TARGETS if t in worlds[0].vocab)
    episodes = generate_episodes(worlds, targets, per_room_type=40, seed=7)
    return worlds, tables, targets, episodes


def _spl(model, tables, episodes) -> float:
    return summarize(evaluate_vec(model.eval(), tables, episodes), n_boot=0)["spl"]


def _train(world_set, seed: int) -> tuple[float, float]:
    worlds, tables, targets, episodes = world_set
    torch.manual_seed(seed)
    model = build_policy(PolicyConfig(affinity="none"))
    before = _spl(model, tables, episodes)
    model.train()
    cfg = RunConfig(
        seed=seed,
        algo=A2CConfig(backend="single", workers=1, envs_per_worker=64, rollout=8, lr=1e-3),
    )
    opt = torch.optim.Adam(model.parameters(), lr=cfg.algo.lr, eps=1e-5)
    sampler = EpisodeSampler(worlds, targets, seed)
    a = cfg.algo
    trainer = sync.SyncTrainer(
        cfg, model, opt, lambda s: sync.ZoneTask(tables, sampler, a.envs_per_worker, a.gamma, s)
    )
    for _ in range(UPDATES):
        trainer.update(trainer.rollout())
    after = _spl(model, tables, episodes)
    print(f"untrained SPL {before:.3f}, after {UPDATES} updates {after:.3f}")
    return before, after


@pytest.mark.slow
def test_short_a2c_run_beats_the_untrained_policy(world_set):
    before, after = _train(world_set, seed=0)
    assert after >= before + MARGIN, (before, after)


@pytest.mark.slow
def test_flipped_policy_gradient_does_not(world_set, monkeypatch):
    def flipped(log_probs, advantages, *args, **kwargs):
        return policy_value_loss(log_probs, -advantages, *args, **kwargs)

    monkeypatch.setattr(sync, "policy_value_loss", flipped)
    before, after = _train(world_set, seed=0)
    assert after < before + MARGIN, (before, after)
    assert np.isfinite(after)
