"""``model.fresh_first``: the actor chooses among the zones the training-free rules consider
(unvisited first, then zones with cells left to search), in tensor form
(``fresh_first_mask``). Checked against the rules' own sets on real iTHOR episodes and on
hand-made batches; a policy built with it never puts probability elsewhere, and checkpoints
keep the setting (tests/policy/test_model.py)."""

from __future__ import annotations

import numpy as np
import torch

from loat_graph.baselines.zone_agents import RandomZoneAgent, searchable
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import N_SCALARS, ZonePolicy, fresh_first_mask
from tests.policy.test_model import D, V, make_batch, make_policy


class _Checking(RandomZoneAgent):
    """A random zone agent that, at every decision, compares the mask of its observation's
    batch with the rules' candidate sets (``fresh``, then ``search_fallback``'s), and the
    batch's two inputs of the mask with what the rules read (``visited``, ``searchable``)."""

    stages = {"fresh": 0, "search": 0, "any": 0}

    def choose(self, obs, env):
        fresh = obs.valid & ~obs.visited
        cand = obs.valid & searchable(env)
        stage = "fresh" if fresh.any() else ("search" if cand.any() else "any")
        rule = {"fresh": fresh, "search": cand, "any": obs.valid}[stage]
        batch = zone_batch(obs, env.graph)
        np.testing.assert_array_equal(fresh_first_mask(batch)[0].numpy(), rule)
        np.testing.assert_array_equal(batch.scalars[0, :, 1].numpy() > 0.5, obs.visited)
        np.testing.assert_array_equal(batch.scalars[0, :, N_SCALARS].numpy() < 1, searchable(env))
        type(self).stages[stage] += 1
        return super().choose(obs, env)


def test_the_mask_is_the_rules_candidate_sets_on_real_episodes():
    episodes = load_episodes(suite_episode_file("small", "val"))
    run_episodes(_Checking(), episodes, progress=False)
    # Episodes end at first sight, so nearly every decision has an unvisited zone left; the
    # later stages are checked through their inputs above and by hand below.
    assert _Checking.stages["fresh"] > 3000 and _Checking.stages["search"] >= 1


def test_each_stage_of_the_mask_by_hand():
    b = make_batch(3)
    s = b.scalars.clone()
    s[..., 1] = torch.tensor([[1, 0, 1, 0], [1, 1, 1, 1], [1, 1, 1, 1]], dtype=torch.float32)
    s[..., N_SCALARS] = torch.tensor([[1, 1, 1, 1], [1.0, 0.5, 1, 0.2], [1, 1, 1, 1]])
    valid = torch.tensor([[True, True, True, False], [True] * 4, [True, False, True, True]])
    batch = type(b)(**{**b.__dict__, "scalars": s, "valid": valid})
    mask = fresh_first_mask(batch)
    assert mask.tolist() == [
        [False, True, False, False],  # the one valid unvisited zone
        [False, True, False, True],  # all visited: the zones with cells left
        [True, False, True, True],  # nothing left anywhere: every valid zone
    ]
    torch.manual_seed(0)
    emb = torch.nn.functional.normalize(torch.randn(V, D), dim=-1)
    pol = ZonePolicy(emb, torch.eye(V), affinity="none", hidden=16, fresh_first=True)
    for seed in range(5):
        out = pol.act(batch, pol.initial_hidden(3), generator=torch.Generator().manual_seed(seed))
        assert mask[torch.arange(3), out.action].all()
        assert torch.isinf(out.logits[~mask]).all()
    seq = pol.evaluate_actions([batch], out.action[None], pol.initial_hidden(3), torch.ones(1, 3))
    assert torch.isinf(seq.logits[0][~mask]).all() and torch.isfinite(seq.log_prob).all()
    plain = make_policy("none")
    assert torch.isfinite(plain.act(batch, plain.initial_hidden(3)).logits[valid]).all()
