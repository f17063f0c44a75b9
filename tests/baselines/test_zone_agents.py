"""The zone-level baselines on real iTHOR scenes: exact choices on hand-checked cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loat_graph.baselines import (
    LLMGreedyAgent,
    NearestUnvisitedAgent,
    OracleZoneAgent,
    RandomZoneAgent,
    llm_relevance,
    searchable,
    zone_relevance_scores,
)
from loat_graph.eval.evaluate import run_episodes
from loat_graph.paths import conf_dir
from loat_graph.policy.agent import ZoneAgent
from loat_graph.scenes import vocabulary
from tests.baselines.conftest import zone_env

AGENTS = {
    "random_zone": RandomZoneAgent,
    "nearest_unvisited": NearestUnvisitedAgent,
    "llm_greedy": LLMGreedyAgent,
    "oracle_zone": OracleZoneAgent,
}


@pytest.fixture(scope="module")
def llm():
    return LLMGreedyAgent()


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_config_instantiates(name):
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name="eval", overrides=[f"agent={name}"])
    agent = instantiate(cfg.agent)
    assert type(agent) is AGENTS[name] and isinstance(agent, ZoneAgent)
    assert agent.graphs.settings.n_zones == 8 and agent.graphs.settings.method == "position"


def test_random_zone_is_valid_and_seeded():
    agent = RandomZoneAgent()
    picks = []
    for _ in range(2):
        _, zenv, obs = zone_env(agent, "FloorPlan1", "Apple", seed=3)
        picks.append([agent.choose(obs, zenv) for _ in range(20)])
    assert picks[0] == picks[1] and len(set(picks[0])) > 1
    assert all(obs.valid[z] for z in picks[0])


def test_nearest_unvisited_takes_the_nearest_anchor_then_searches():
    agent = NearestUnvisitedAgent()
    env, zenv, obs = zone_env(agent, "FloorPlan1", "Apple", seed=0)
    d = obs.anchor_dist
    assert agent.choose(obs, zenv) == int(np.argmin(np.where(obs.valid, d, np.inf)))
    order = []
    while obs is not None and not obs.visited.all():
        zone = agent.choose(obs, zenv)
        fresh = obs.valid & ~obs.visited
        assert not obs.visited[zone]
        assert obs.anchor_dist[zone] == obs.anchor_dist[fresh].min()
        order.append(zone)
        obs, _ = zenv.step(zone)
    if obs is not None:  # every zone visited: a local search of a zone with unreached cells
        zone = agent.choose(obs, zenv)
        assert searchable(zenv)[zone] and obs.valid[zone]
        cells_before = int(zenv.visited_cells.sum())
        zenv.step(zone)
        assert env.done or zenv.visited_cells.sum() > cells_before
    assert len(order) == len(set(order))


def test_llm_greedy_scores_apple_in_floorplan1(llm):
    """FloorPlan1 records 19 landmark types; the table calls CounterTop and Fridge relevant to an
    Apple, so A_G = 1/2 on each. Zones 4 and 7 record {CounterTop, LightSwitch, Stool}: mean 1/6;
    zone 2 holds both relevant ones among 8 types: 2 * (1/2) / 8 = 1/8."""
    vocab = vocabulary()
    _, zenv, obs = zone_env(llm, "FloorPlan1", "Apple", seed=0)
    graph = zenv.graph
    recorded = (graph.features > 0).any(0)
    obs = dataclasses.replace(obs, features=np.asarray(graph.features), present=recorded)
    rel = llm.relevance[vocab.index("Apple")]
    assert [vocab[i] for i in np.flatnonzero(rel * recorded)] == ["CounterTop", "Fridge"]
    score, a_g = llm.scores(obs)
    assert a_g[vocab.index("Fridge")] == pytest.approx(0.5)
    assert a_g.sum() == pytest.approx(1.0)
    members = [{vocab[i] for i in np.flatnonzero(graph.features[k] > 0)} for k in range(8)]
    assert members[4] == members[7] == {"CounterTop", "LightSwitch", "Stool"}
    assert {"CounterTop", "Fridge"} <= members[2] and len(members[2]) == 8
    assert score[4] == pytest.approx(1 / 6) and score[7] == pytest.approx(1 / 6)
    assert score[2] == pytest.approx(1 / 8)
    zone = llm.choose(obs, zenv)
    best = [k for k in (4, 7) if obs.valid[k] and not obs.visited[k]]
    assert zone == min(best, key=lambda k: (obs.anchor_dist[k], k))
    # the sum of A_G over a zone's objects ranks zone 2 (both relevant types) first
    s_sum, _ = zone_relevance_scores(rel, obs.features, obs.present, "sum")
    assert s_sum[2] == pytest.approx(1.0) and s_sum[4] == pytest.approx(0.5)


def test_llm_greedy_goes_to_a_recorded_target_first(llm):
    vocab = vocabulary()
    _, zenv, obs = zone_env(llm, "FloorPlan1", "Fridge", seed=0)
    zone = llm.choose(obs, zenv)
    f = obs.features[:, vocab.index("Fridge")]
    assert f[zone] == f[obs.valid & ~obs.visited].max() > 0


def test_llm_relevance_matches_the_policy_build():
    rel = llm_relevance()
    v = vocabulary()
    assert rel.shape == (len(v), len(v)) and set(np.unique(rel)) <= {0.0, 1.0}
    assert np.all(np.diag(rel) == 1.0)


@pytest.mark.slow
def test_oracle_zone_solves_test_episodes(small_test_episodes):
    eps = small_test_episodes[::100][:8]
    results = run_episodes(OracleZoneAgent(), eps, progress=False)
    assert all(r.success for r in results)
    assert all(r.steps >= r.shortest_path for r in results)
    assert np.mean([r.spl for r in results]) > 0.7
    # a strong reference: never worse than the exploring baselines on the same episodes
    near = run_episodes(NearestUnvisitedAgent(), eps, progress=False)
    assert sum(r.steps for r in results) <= sum(r.steps for r in near)
