"""Each picture of loat_graph.viz is written as a non-empty PNG for a real episode."""

from __future__ import annotations

import pytest
import torch

from loat_graph.baselines import LLMGreedyAgent
from loat_graph.baselines.affinities import near_target
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.scenes import vocabulary
from loat_graph.sim.world import load_world
from loat_graph.viz import plot_affinities, plot_episode, plot_gamma, record_episode

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def episode():
    eps = load_episodes(suite_episode_file("small", "test"))
    return next(e for e in eps if e.scene == "FloorPlan22" and e.shortest_path >= 8)


@pytest.fixture(scope="module")
def loat_record(episode):
    torch.manual_seed(0)
    policy = build_policy(PolicyConfig(affinity="loat", hidden=16, key_dim=16))
    agent = PolicyAgent(policy, SceneGraphs(use_prior=False))
    return record_episode(agent, episode, seed=1, name="untrained LOAT")


def _is_png(path):
    data = path.read_bytes()
    return data[:8] == PNG and 1_000 < len(data) < 200_000


def test_episode_picture(tmp_path, episode):
    rec = record_episode(LLMGreedyAgent(), episode, seed=0)
    assert rec.trace and sum(t["steps"] for t in rec.trace) == rec.steps
    plot_episode(rec, tmp_path / "episode.png")
    assert _is_png(tmp_path / "episode.png")


def test_affinity_picture(tmp_path, loat_record, episode):
    info = loat_record.trace[0]
    vocab = vocabulary()
    assert info["affinity"].shape == (len(vocab),) and info["affinity"].sum() == pytest.approx(1)
    near = near_target(load_world(episode.scene).scene, episode.target, vocab)
    plot_affinities(
        vocab,
        info["present"],
        {"fused": info["affinity"]},
        episode.target,
        near,
        path=tmp_path / "aff.png",
    )
    assert _is_png(tmp_path / "aff.png")


def test_gamma_picture(tmp_path, loat_record):
    gam = loat_record.gammas
    assert len(gam) == len(loat_record.trace) and all(0.0 <= g <= 1.0 for g in gam)
    plot_gamma(loat_record, tmp_path / "gamma.png")
    assert _is_png(tmp_path / "gamma.png")


def test_gamma_needs_a_policy_trace(episode):
    rec = record_episode(LLMGreedyAgent(), episode, seed=0)
    assert rec.trace and rec.gammas == []  # a baseline's decisions carry no gamma
    with pytest.raises(ValueError, match="no gamma"):
        plot_gamma(rec)
    # the record keeps the environment's outcome: low-level steps, not decisions
    assert rec.success and rec.agent == "LLMGreedyAgent"
    assert episode.shortest_path <= rec.steps <= load_world(episode.scene).max_steps
    assert rec.steps > len(rec.trace)
