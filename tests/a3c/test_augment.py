"""The synchronous trainers' training options: against over-fitting the training scenes, the
learning rate annealed linearly over the budget (continued by a resumed run), decoupled weight
decay, the map-prior dropout and the zone-graph variants of training episodes (validation and
evaluation keep the whole map); and the potential-based progress reward (``progress_reward``)."""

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


def test_progress_reward_is_potential_based_shaping(small_set):
    """The same episodes and zone choices with and without ``progress_reward``: the shaped
    rewards differ by c (d - gamma^k d') alone, so an ended episode's shaping, discounted by its
    decisions' gamma^k, sums to c d(s_0) whatever the choices were (the telescoping sum behind
    Ng et al. 1999's invariance of the optimal policy)."""
    worlds, tables, targets = small_set
    sampler = EpisodeSampler(worlds, targets, 0)
    c, n = 0.05, 16
    plain = sync.ZoneTask(tables, sampler, n, 0.99, 3)
    shaped = sync.ZoneTask(tables, sampler, n, 0.99, 3, progress_reward=c)
    start = shaped.episodes.distances(shaped.env)  # d(s_0) of each slot's episode
    assert np.isfinite(start).all() and (start > 0).all()
    total, scale = np.zeros(n), np.ones(n)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(60):
        zones = rng.integers(tables.k, size=n)
        a, b = plain.step(zones), shaped.step(zones)
        assert np.array_equal(a.discount, b.discount) and np.array_equal(a.done, b.done)
        total += scale * (b.reward - a.reward)
        scale *= b.discount
        for i in np.flatnonzero(b.done):
            assert total[i] == pytest.approx(c * start[i], abs=1e-9), i
            ended += 1
        start = np.where(b.done, shaped.episodes.distances(shaped.env), start)
        total, scale = np.where(b.done, 0.0, total), np.where(b.done, 1.0, scale)
    assert ended >= 20
    assert not np.allclose(total, 0.0)  # the running episodes were shaped too


@pytest.mark.parametrize(
    ("key", "on", "out_of_range", "message"),
    [
        ("map_dropout", 0.2, 1.0, r"must be in \[0, 1\)"),
        ("zone_variants", 2, 0, r"must be in \[1, 16\]"),
    ],
)
def test_augmentations_are_refused_where_they_do_nothing(key, on, out_of_range, message):
    with pytest.raises(ValueError, match=f"{key}: {message}"):
        RunConfig(algo=PPOConfig(), **{key: out_of_range})
    with pytest.raises(ValueError, match=f"{key}: is an augmentation"):
        RunConfig(algo=A3CConfig(), **{key: on})
    with pytest.raises(ValueError, match=f"{key}: is an augmentation"):
        RunConfig(algo=PPOConfig(), method="lowlevel", **{key: on})
    assert getattr(RunConfig(algo=PPOConfig(), **{key: on}), key) == on


def test_progress_reward_is_refused_where_it_does_nothing():
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(
            ValueError, match=r"progress_reward: (must be in \[0, 100\]|expected a finite)"
        ):
            RunConfig(algo=PPOConfig(), progress_reward=bad)
    for kw in ({"algo": A3CConfig()}, {"algo": PPOConfig(), "method": "lowlevel"}):
        with pytest.raises(ValueError, match="progress_reward: is a training reward"):
            RunConfig(progress_reward=0.05, **kw)
    assert RunConfig(algo=A2CConfig(), progress_reward=0.05).progress_reward == 0.05


def _tiny_run(tmp_path, **changes) -> RunConfig:
    """Train a 300-decision single-process PPO run of tests.a3c.test_sync's small settings with
    ``changes`` into ``tmp_path / "run"``; returns its settings."""
    from dataclasses import replace

    from loat_graph.a3c import trainer
    from tests.a3c.test_sync import _small

    algo = PPOConfig(
        backend="single",
        workers=1,
        envs_per_worker=8,
        rollout=4,
        minibatches=2,
        total_decisions=300,
    )
    s = replace(_small(tmp_path, algo), **changes)
    trainer.train(s)
    return s


def test_zone_memory_checkpoint_round_trip(tmp_path):

    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.checkpoint import read_checkpoint

    _tiny_run(tmp_path, policy=PolicyConfig(zone_memory=True))
    doc = read_checkpoint(tmp_path / "run" / "best.pt")
    assert doc["architecture"]["zone_memory"] is True
    model = ZoneMethod.model_from_checkpoint(doc)
    assert model.zone_memory and model.n_scalars == 7
    plain = read_checkpoint(data_dir() / "checkpoints" / "hoz.pt")  # released: no such key
    assert "zone_memory" not in plain["architecture"]
    assert not ZoneMethod.model_from_checkpoint(plain).zone_memory


def test_zone_variants_map_training_rooms_by_other_clusterings(small_set):
    """``zone_variants``: more rows in the tables, keyed scene@j, holding the zone graphs of the
    same rooms clustered with other seeds (same K, other partitions); the episode stream is
    unchanged with 1 and spread over the variants with more."""
    from dataclasses import replace

    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.vec_zone_env import variant_key

    worlds, tables, targets = small_set
    more = [SceneGraphs(replace(ZoneSettings(), seed=j)) for j in (1, 2)]
    varied = ZoneTables(worlds, SceneGraphs(), variants=more)
    assert varied.names == [*SCENES, *(variant_key(n, j) for j in (1, 2) for n in SCENES)]
    only = ZoneTables(worlds, SceneGraphs(), variants=more, variant_scenes={SCENES[0]})
    assert only.names == [*SCENES, variant_key(SCENES[0], 1), variant_key(SCENES[0], 2)]
    for name in SCENES:  # the run's own rows are untouched
        i, j = tables.index[name], varied.index[name]
        assert np.array_equal(tables.features0[i], varied.features0[j])
        assert np.array_equal(
            tables.anchor_dist[tables.offset[i] : tables.offset[i] + 5],
            varied.anchor_dist[varied.offset[j] : varied.offset[j] + 5],
        )
    for j, g in enumerate(more, 1):
        row = varied.index[variant_key(SCENES[0], j)]
        graph, prior = g.get(SCENES[0])
        assert np.array_equal(varied.features0[row], graph.features)
        assert np.array_equal(varied.prior[row], prior)
        own = SceneGraphs().graph(SCENES[0]).pose_zone
        assert not np.array_equal(graph.pose_zone, own)  # another partition of the room
        assert graph.n_zones == varied.k

    sampler = EpisodeSampler(worlds, targets, 0)
    plain, one = VecZoneEnv(varied, 300), VecZoneEnv(varied, 300)
    sync.TrainingEpisodes(sampler, 5).fill(plain, np.arange(300))
    sync.TrainingEpisodes(sampler, 5, zone_variants=1).fill(one, np.arange(300))
    assert np.array_equal(plain.scene, one.scene) and np.array_equal(plain.pose, one.pose)
    spread = VecZoneEnv(varied, 300)
    sync.TrainingEpisodes(sampler, 5, zone_variants=3).fill(spread, np.arange(300))
    first = [varied.index[k] for k in (SCENES[0], *(variant_key(SCENES[0], j) for j in (1, 2)))]
    rows = np.bincount(spread.scene, minlength=len(varied.names))[first]
    assert (rows > 30).all(), rows  # about a third of the first room's episodes on each graph


def test_zone_variants_duplicate_the_training_rooms_only(small_set):
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.episodes import load_episodes, suite_episode_file

    worlds, _, _ = small_set
    method = ZoneMethod(RunConfig(algo=PPOConfig(), zone_variants=3))
    val = load_episodes(suite_episode_file("hoz22", "val"))[:2]
    method.prepare(worlds, val)
    keys = set(method.tables.names)
    assert {f"{n}@{j}" for n in SCENES for j in (1, 2)} <= keys  # the training rooms, twice more
    assert not any("@" in k and k.split("@")[0] not in SCENES for k in keys)  # val rooms: once


def test_target_prior_pose_model_round_trip(tmp_path):
    """``target_prior=pose_model``: the run's tables hold the pose model's zone means as the
    target prior the policy reads (``ZoneBatch`` scalar), its checkpoint records the setting and
    its evaluation agent gets the same graphs; checkpoints written before the field are
    ``room``."""

    from loat_graph.a3c.method import load_agent
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.checkpoint import read_checkpoint

    s = _tiny_run(tmp_path, target_prior="pose_model")
    doc = read_checkpoint(tmp_path / "run" / "best.pt")
    assert doc["config"]["target_prior"] == "pose_model"
    agent = load_agent(tmp_path / "run" / "best.pt")
    assert agent.graphs.target_prior == "pose_model"
    method = ZoneMethod(s)
    world = load_world(SCENES[0])
    method.prepare([world], [])
    _, feats = SceneGraphs(target_prior="pose_model").get(SCENES[0])
    row = method.tables.index[SCENES[0]]
    assert np.array_equal(method.tables.prior[row], feats)
    assert not np.array_equal(feats, SceneGraphs().get(SCENES[0])[1])
    released = data_dir() / "checkpoints" / "hoz.pt"  # the study's: trained with the setting
    assert read_checkpoint(released)["config"]["target_prior"] == "pose_model"
    assert load_agent(released).graphs.target_prior == "pose_model"
    old = torch.load(released, map_location="cpu", weights_only=True)
    del old["config"]["target_prior"]  # a checkpoint from before the setting reads as room
    torch.save(old, tmp_path / "old.pt")
    assert load_agent(tmp_path / "old.pt").graphs.target_prior == "room"


def test_walk_goal_pose_model_round_trip(tmp_path):
    """``walk_goal=pose_model``: the run trains and validates on tables whose walks end at the
    scenes' per-target walk goals, its checkpoint records the setting and its evaluation agent
    walks so; checkpoints written before the field are ``anchor``; a resume that changes it (or
    ``target_prior``) is refused naming the key."""
    from dataclasses import replace

    from loat_graph.a3c import trainer
    from loat_graph.a3c.method import load_agent
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.checkpoint import read_checkpoint

    s = _tiny_run(tmp_path, walk_goal="pose_model")
    best = tmp_path / "run" / "best.pt"
    assert read_checkpoint(best)["config"]["walk_goal"] == "pose_model"
    assert load_agent(best).walk_goal == "pose_model"
    method = ZoneMethod(s)
    method.prepare([load_world(SCENES[0])], [])
    t = method.tables
    row = t.index[SCENES[0]]
    goals = SceneGraphs().walk_goals(SCENES[0], "pose_model")  # (K, V)
    g, _ = SceneGraphs().get(SCENES[0])
    for v in (0, 7, 30):  # each zone's distance field is 0 at its goal pose only
        d = t.goal_flat[t.goal_rows[row, v][:, None] + np.arange(g.n_poses)]  # (K, P)
        assert [np.flatnonzero(x == 0).tolist() for x in d] == [[q] for q in goals[:, v]]
    old = torch.load(best, map_location="cpu", weights_only=True)
    del old["config"]["walk_goal"]
    torch.save(old, tmp_path / "old.pt")
    assert load_agent(tmp_path / "old.pt").walk_goal == "anchor"
    for key, value in (("walk_goal", "anchor"), ("target_prior", "pose_model")):
        with pytest.raises(ValueError, match=f"last.pt: {key}: the run was trained with"):
            trainer.train(replace(s, resume=True, **{key: value}))


def test_walk_goal_is_refused_where_it_does_not_apply():
    with pytest.raises(
        ValueError,
        match=r"walk_goal: expected one of \('anchor', 'pose_model', 'pose_model_ties', 'near', 'near_best'\)",
    ):
        RunConfig(walk_goal="goal")
    for walk in ("pose_model", "near"):
        with pytest.raises(ValueError, match=f"walk_goal: {walk} ends the zone method's walks"):
            RunConfig(algo=PPOConfig(), method="lowlevel", walk_goal=walk)
    assert RunConfig(walk_goal="pose_model", use_prior=False).walk_goal == "pose_model"


def test_target_prior_is_refused_where_it_does_not_apply():
    with pytest.raises(ValueError, match=r"target_prior: expected one of \('room', 'pose_model'\)"):
        RunConfig(target_prior="pose")
    with pytest.raises(ValueError, match="target_prior: pose_model is the zone method's"):
        RunConfig(target_prior="pose_model", use_prior=False)
    with pytest.raises(ValueError, match="target_prior: pose_model is the zone method's"):
        RunConfig(algo=PPOConfig(), method="lowlevel", target_prior="pose_model")
    assert RunConfig(target_prior="pose_model").target_prior == "pose_model"
