"""The supervised potential agents: the shipped model loads and separates zones that hold the
target from zones that do not on val scenes, and both agents run whole episodes with the zone
environment's accounting."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from loat_graph.baselines.potential import PotentialAgent, load_potential, rank_auc, training_set
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.suites import load_suite


def test_shipped_model_ranks_target_zones_first_on_val_scenes():
    model = load_potential()
    feats, present, target, prior, label = training_set(
        SceneGraphs(), "val", load_suite("study").seen
    )
    with torch.no_grad():
        scores = model(feats, present, target, prior).reshape(-1).numpy()
    assert rank_auc(scores, label.reshape(-1).numpy()) > 0.8  # 0.5 would be chance


@pytest.mark.parametrize("lookahead", [0, 1])
def test_agents_run_episodes(lookahead):
    episodes = load_episodes(suite_episode_file("small", "val"))[::50]
    results = run_episodes(PotentialAgent(lookahead=lookahead), episodes, progress=False)
    assert len(results) == len(episodes)
    assert np.mean([r.success for r in results]) > 0.8
    assert all(r.steps >= r.shortest_path or not r.success for r in results)


def test_missing_model_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_potential(tmp_path / "none.pt")
