"""The auxiliary target-location loss (``algo.aux_coef`` with ``model.locate_head=true``): its
labels are the training scenes' ground truth (some pose of the zone sees the target), the
head learns them, the policy never reads them, and bad combinations are refused naming the key."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loat_graph.a3c import sync
from loat_graph.a3c.config import A3CConfig, PPOConfig, RunConfig, algo_config
from loat_graph.a3c.zone_method import ZoneMethod
from loat_graph.episodes import EpisodeSampler
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import VecZoneEnv, ZoneTables
from loat_graph.sim.world import load_world

SCENES = ("FloorPlan1", "FloorPlan201", "FloorPlan301")
TARGETS = ("Fridge", "Microwave", "Television", "Laptop", "Sofa", "Mug", "Pillow", "Book")


@pytest.fixture(scope="module")
def small_set():
    worlds = [load_world(n) for n in SCENES]
    graphs = SceneGraphs()
    tables = ZoneTables(worlds, graphs)
    targets = tuple(t for t in TARGETS if any(t in w.eligible_categories() for w in worlds))
    return worlds, graphs, tables, targets


def test_labels_are_the_zone_graphs_ground_truth(small_set):
    worlds, graphs, tables, _ = small_set
    for s, name in enumerate(tables.names):
        g, _ = graphs.get(name)
        assert np.array_equal(tables.located[s], g.full_features > 0), name
    assert 0 < tables.located.mean() < 1  # neither everything nor nothing


def _trainer(small_set, aux_coef: float, seed: int = 0):
    worlds, _, tables, targets = small_set
    algo = PPOConfig(
        backend="single",
        workers=1,
        envs_per_worker=32,
        rollout=4,
        minibatches=2,
        epochs=2,
        lr=1e-3,
        aux_coef=aux_coef,
    )
    cfg = RunConfig(seed=seed, algo=algo, policy=PolicyConfig(locate_head=True))
    torch.manual_seed(seed)
    model = build_policy(cfg.policy)
    opt = torch.optim.Adam(model.parameters(), lr=algo.lr, eps=1e-5)
    sampler = EpisodeSampler(worlds, targets, seed)

    def make(s):
        return sync.ZoneTask(tables, sampler, 32, algo.gamma, s, locate_labels=aux_coef > 0)

    return sync.SyncTrainer(cfg, model, opt, make)


def _locate_loss(model, ro) -> float:
    with torch.no_grad():
        out = model.evaluate_actions(ro.obs, ro.actions, ro.hidden0, ro.starts)
        flat = ro.obs[0].stack(ro.obs)
        return float(sync.locate_loss(out.locate.reshape(ro.labels.shape), ro.labels, flat.valid))


def test_the_head_learns_the_labels(small_set):
    t = _trainer(small_set, aux_coef=1.0)
    probe = t.rollout()  # a fixed rollout to measure the head on
    assert probe.labels is not None and probe.labels.shape == (4 * 32, len(t.task.env.t.located[0]))
    before = _locate_loss(t.model, probe)
    for _ in range(25):
        t.update(t.rollout())
    after = _locate_loss(t.model, probe)
    print(f"locate loss {before:.3f} -> {after:.3f}")
    assert after < before - 0.1, (before, after)


def test_without_the_loss_the_head_is_not_trained(small_set):
    t = _trainer(small_set, aux_coef=0.0)
    head0 = {k: v.clone() for k, v in t.model.locate.state_dict().items()}
    actor0 = t.model.actor[0].weight.clone()
    for _ in range(3):
        ro = t.rollout()
        assert ro.labels is None
        t.update(ro)
    assert all(torch.equal(head0[k], v) for k, v in t.model.locate.state_dict().items())
    assert not torch.equal(actor0, t.model.actor[0].weight)  # the rest did train


def test_the_head_does_not_change_how_the_policy_acts(small_set):
    _, _, tables, _ = small_set
    torch.manual_seed(0)
    plain = build_policy(PolicyConfig())
    torch.manual_seed(0)
    located = build_policy(PolicyConfig(locate_head=True))
    located.load_state_dict(plain.state_dict(), strict=False)
    env = VecZoneEnv(tables, 3)
    for i, (scene, target) in enumerate(zip(SCENES, ("Fridge", "Sofa", "Pillow"), strict=True)):
        env.reset_one(i, scene, target, 0, 10)
    batch = env.batch()
    h = plain.initial_hidden(3)
    a, b = plain.act(batch, h, deterministic=True), located.act(batch, h, deterministic=True)
    assert torch.equal(a.logits, b.logits) and torch.equal(a.value, b.value)


def test_a_checkpoint_keeps_the_head(small_set):
    model = build_policy(PolicyConfig(locate_head=True))
    method = ZoneMethod.__new__(ZoneMethod)
    arch = ZoneMethod.architecture(method, model)
    assert arch["locate_head"] is True
    back = ZoneMethod.model_from_checkpoint({"model": model.state_dict(), "architecture": arch})
    assert back.locate is not None
    assert "locate_head" not in ZoneMethod.architecture(method, build_policy(PolicyConfig()))


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"algo": PPOConfig(aux_coef=0.5)}, "algo.aux_coef"),  # no head to train
        (
            {"algo": PPOConfig(aux_coef=0.5), "method": "lowlevel"},
            "algo.aux_coef",
        ),
    ],
)
def test_bad_combinations_name_the_key(kwargs, key):
    with pytest.raises(ValueError, match=key):
        RunConfig(**kwargs)


def test_bad_values_name_the_key():
    with pytest.raises(ValueError, match="algo.aux_coef"):
        PPOConfig(aux_coef=-1.0)
    with pytest.raises(ValueError, match="algo.aux_coef"):
        algo_config({"name": "a3c", "aux_coef": 0.5})
    assert "aux_coef" not in A3CConfig.__dataclass_fields__
