"""``model.rule_prior``: the actor as a residual on a rule (``rule_logits``: the zone's target
prior updated on the episode's search, per expected action cost). The rule's scores by hand and
on real iTHOR episodes; the untrained residual acts as the rule; the learned part still trains;
checkpoints keep the setting; bad settings are refused naming the key."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from loat_graph.baselines.zone_agents import RandomZoneAgent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import (
    N_SCALARS,
    RULE_FLOOR,
    RULE_SEARCH_COST,
    ZonePolicy,
    rule_logits,
)
from loat_graph.validation import SettingError
from tests.policy.test_model import D, V, make_batch


def _policy(rule_prior: float, seed: int = 0) -> ZonePolicy:
    torch.manual_seed(seed)
    emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
    return ZonePolicy(emb, torch.eye(V), affinity="none", hidden=16, rule_prior=rule_prior)


def test_rule_scores_by_hand():
    b = make_batch(1)
    s = b.scalars.clone()
    s[0, :, 2] = torch.tensor([0.0, 0.0, 0.5, 0.0])  # actions to the anchor / 100
    s[0, :, 3] = torch.tensor([0.4, 0.4, 0.4, 0.0])  # target prior
    s[0, :, N_SCALARS] = torch.tensor([0.0, 0.5, 0.0, 0.0])  # share of cells reached
    r = rule_logits(type(b)(**{**b.__dict__, "scalars": s}))[0]
    assert r[0].item() == pytest.approx(math.log(0.4), abs=1e-6)  # unsearched: the prior
    # Bayes on half the cells searched without a sighting: 0.4 * 0.5 / (1 - 0.2) = 0.25.
    assert r[1].item() == pytest.approx(math.log(0.25), abs=1e-6)
    assert r[2].item() == pytest.approx(math.log(0.4) - math.log1p(50 / RULE_SEARCH_COST), abs=1e-6)
    assert r[3].item() == pytest.approx(math.log(RULE_FLOOR), abs=1e-6)  # no belief: the floor
    s[0, 0, N_SCALARS] = 1.0  # every cell reached: nothing left to find there
    assert rule_logits(type(b)(**{**b.__dict__, "scalars": s}))[0, 0].item() == pytest.approx(
        math.log(RULE_FLOOR), abs=1e-6
    )


class _Recording(RandomZoneAgent):
    """A random zone agent (the pose-model prior's graphs) that keeps every decision's batch."""

    def __init__(self) -> None:
        super().__init__()
        from loat_graph.graph import ZoneSettings
        from loat_graph.policy.graphs import SceneGraphs

        self.graphs = SceneGraphs(ZoneSettings(), use_prior=True, target_prior="pose_model")
        self.batches, self.obs = [], []

    def choose(self, obs, env):
        self.batches.append(zone_batch(obs, env.graph))
        self.obs.append(obs)
        return super().choose(obs, env)


def test_on_real_episodes_the_untrained_residual_is_the_rule():
    """On `small` val episodes under ``target_prior=pose_model``: the rule's scores read the
    observation's prior, coverage and distance; the untrained residual's greedy choice is their
    argmax over the valid zones, for any network seed; without the rule term it is not."""
    agent = _Recording()
    run_episodes(agent, load_episodes(suite_episode_file("small", "val"))[:40], progress=False)
    assert len(agent.batches) > 100
    for batch, obs in zip(agent.batches[:50], agent.obs[:50], strict=True):
        p, u = obs.prior_target.astype(np.float64), obs.coverage.astype(np.float64)
        belief = np.maximum(p * (1 - u) / np.maximum(1 - p * u, 1e-6), RULE_FLOOR)
        expect = np.log(belief) - np.log1p(obs.anchor_dist * 100 / RULE_SEARCH_COST)
        np.testing.assert_allclose(rule_logits(batch)[0].numpy(), expect, atol=1e-5)
    from loat_graph.policy.model import ZoneBatch

    batch = ZoneBatch.stack(agent.batches)
    rule = rule_logits(batch).masked_fill(~batch.valid, float("-inf")).argmax(-1)
    n = len(agent.batches)
    from loat_graph.policy.build import PolicyConfig, build_policy

    for seed in (0, 1):
        torch.manual_seed(seed)
        pol = build_policy(PolicyConfig(rule_prior=1.0))
        out = pol.act(batch, pol.initial_hidden(n), deterministic=True)
        assert torch.equal(out.action, rule)
    plain = build_policy(PolicyConfig())
    out = plain.act(batch, plain.initial_hidden(n), deterministic=True)
    assert (out.action != rule).float().mean() > 0.3


def test_the_rule_agent_is_the_untrained_residual(tmp_path):
    """``agent=potential_searched`` and an untrained ``model.rule_prior`` policy under
    ``target_prior=pose_model`` take the same walks on real episodes: one rule, two readers."""
    from hydra.utils import instantiate

    from loat_graph.a3c.method import load_agent
    from loat_graph.conf.schema import compose
    from loat_graph.runtime.checkpoints import untrained_checkpoint

    episodes = load_episodes(suite_episode_file("small", "val"))[:30]
    rule = run_episodes(
        instantiate(compose("eval", ["agent=potential_searched"]).agent), episodes, progress=False
    )
    ck = untrained_checkpoint(
        tmp_path / "u.pt", "none", seed=3, target_prior="pose_model", rule_prior=2.0
    )
    learned = run_episodes(load_agent(ck), episodes, progress=False)
    assert [(r.success, r.steps) for r in rule] == [(r.success, r.steps) for r in learned]
    plain = untrained_checkpoint(tmp_path / "p.pt", "none", seed=3, target_prior="pose_model")
    other = run_episodes(load_agent(plain), episodes, progress=False)
    assert [r.steps for r in other] != [r.steps for r in rule]


def test_the_learned_part_trains_from_its_zero_start():
    pol = _policy(2.0)
    assert (pol.actor[-1].weight == 0).all() and (pol.actor[-1].bias == 0).all()
    batch = make_batch(4)
    out = pol.act(batch, pol.initial_hidden(4))
    scale = torch.softmax(2.0 * rule_logits(batch), -1)
    assert torch.allclose(out.logits.softmax(-1), scale, atol=1e-6)  # beta sets the temperature
    seq = pol.evaluate_actions([batch], out.action[None], pol.initial_hidden(4), torch.ones(1, 4))
    seq.log_prob.sum().backward()
    assert pol.actor[-1].weight.grad.abs().sum() > 0


def test_checkpoints_keep_the_setting(tmp_path):
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.build import PolicyConfig, build_policy
    from loat_graph.policy.checkpoint import read_checkpoint, save_checkpoint

    for beta in (0.0, 1.5):
        cfg = RunConfig(policy=PolicyConfig(rule_prior=beta))
        model = build_policy(cfg.policy)
        arch = ZoneMethod.architecture(ZoneMethod.__new__(ZoneMethod), model)
        assert ("rule_prior" in arch) == (beta > 0)  # absent when off: older checkpoints unchanged
        ck = save_checkpoint(tmp_path / f"m{beta}.pt", model, arch, cfg.to_dict(), {})
        assert ZoneMethod.model_from_checkpoint(read_checkpoint(ck)).rule_prior == beta


def test_bad_settings_are_refused_naming_the_key():
    from loat_graph.a3c.config import RunConfig
    from loat_graph.policy.build import PolicyConfig

    with pytest.raises(SettingError, match=r"^model\.rule_prior: must be >= 0"):
        PolicyConfig(rule_prior=-1.0)
    with pytest.raises(SettingError, match=r"^model\.rule_prior: 1.0 > 0 .* use_prior=False"):
        RunConfig(policy=PolicyConfig(rule_prior=1.0), use_prior=False)
    with pytest.raises(ValueError, match="rule_prior=-0.5 must be >= 0"):
        _policy(-0.5)
