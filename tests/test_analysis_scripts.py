"""The analysis scripts: failure_modes.py (its outcomes are loat-eval's) and val_curves.py (its
table reads a run's scalars.csv)."""

from __future__ import annotations

import csv
import json
import sys
from collections import Counter

import numpy as np
import pytest
import torch

from loat_graph.a3c.method import load_agent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.metrics import summarize
from loat_graph.paths import data_dir
from tests.scripts import load_script


@pytest.mark.slow
def test_failure_modes_counts_the_agents_own_outcomes(tmp_path):
    ck = data_dir() / "checkpoints" / "hoz.pt"
    out = tmp_path / "f.json"
    args = ["--checkpoint", str(ck), "--split", "val", "--long-only", "--limit", "60"]
    assert load_script("failure_modes").main([*args, "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    episodes = [
        e for e in load_episodes(suite_episode_file("small", "val")) if e.shortest_path >= 5
    ]
    results = run_episodes(load_agent(ck), episodes[:60], progress=False)
    ref = summarize(results, n_boot=0)
    assert s["n"] == 60 and s["failed"]["episodes"] + s["succeeded"]["episodes"] == 60
    assert s["failed"]["episodes"] == sum(not r.success for r in results)
    for name, ok in (("failed", False), ("succeeded", True)):  # the rooms of each group
        assert s[name]["scenes"] == dict(Counter(r.scene for r in results if r.success == ok))
    assert s["spl"] == pytest.approx(ref["spl"])
    decisions = sum(sum(g["decisions"].values()) for g in (s["failed"], s["succeeded"]))
    assert decisions >= 60  # every episode made at least one decision


def test_val_curves_reads_the_run(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    cols = ["decisions", "train_sr", "train_spl", "val_sr", "val_spl"]
    rows = [
        [100, 0.5, 0.2, "", ""],
        [200, 0.9, 0.4, "", ""],
        [200, "", "", 0.8, 0.55],
        [400, 1.0, 0.6, "", ""],
        [400, "", "", 0.7, 0.5],
    ]
    with (run / "scalars.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    out = tmp_path / "c.json"
    assert load_script("val_curves").main([str(run), "--json", str(out)]) == 0
    c = json.loads(out.read_text())[0]
    assert c["best_spl"] == 0.55 and c["best_at"] == 200
    assert c["train_sr_late"] == 1.0  # the last 10% of the decisions: the row at 400
    assert "0.550 (0k)" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="does not exist"):
        load_script("val_curves").main([str(tmp_path / "nothing")])
    # --every 400: only the validation at 400 is a column (the best is still over both);
    # --mean-from 200: the mean of both validations
    assert load_script("val_curves").main([str(run), "--every", "400", "--mean-from", "200"]) == 0
    head, _, row = capsys.readouterr().out.splitlines()
    assert head.split(" | ")[1:3] == ["0k", "best (at)"] and "mean (>= 0k)" in head
    assert row.split(" | ")[1:4] == ["0.500", "0.550 (0k)", "0.525"]


def test_locate_auc_scores_the_head_and_the_potential_model_on_the_same_zones(tmp_path):
    """scripts/locate_auc.py: both models are scored on the first decisions' valid zones with the
    ground-truth labels; a head that reads the labels' complement must rank at AUC 0."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.build import PolicyConfig, build_policy
    from loat_graph.policy.checkpoint import save_checkpoint

    script = load_script("locate_auc")
    cfg = RunConfig(policy=PolicyConfig(locate_head=True))
    model = build_policy(cfg.policy)
    arch = ZoneMethod.architecture(ZoneMethod.__new__(ZoneMethod), model)
    ck = save_checkpoint(tmp_path / "m.pt", model, arch, cfg.to_dict(), {})
    out = tmp_path / "auc.json"
    assert script.main(["--checkpoint", str(ck), "--limit", "40", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["episodes"] == 40 and 0 < s["positive_share"] < 1
    for name in ("policy_head", "potential_model"):
        assert 0.0 <= s[name]["auc"] <= 1.0
    assert s["potential_model"]["auc"] > 0.6  # the shipped model ranks better than chance
    # the AUC is of the labels: scores equal to the negated labels rank at exactly 0
    episodes = load_episodes(suite_episode_file("small", "val"))[:40]
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.policy.vec_zone_env import ZoneTables
    from loat_graph.sim.world import load_world

    tables = ZoneTables([load_world(n) for n in sorted({e.scene for e in episodes})], SceneGraphs())
    batch, labels = script.first_decisions(episodes, tables)
    valid = batch.valid.numpy()
    assert script.aucs(-labels.astype(float), labels, valid)["auc"] == pytest.approx(0.0)
    assert script.aucs(labels.astype(float), labels, valid)["auc"] == pytest.approx(1.0)


def test_locate_auc_reads_the_checkpoints_prior_and_feeds_the_potential_model_the_room_prior(
    tmp_path,
):
    """A run trained with ``target_prior=pose_model``: its head is scored on that prior's inputs
    (recorded in the JSON), while the potential model still reads the room prior it was trained
    on, so its AUC equals the one of a room-prior run on the same episodes."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.zone_method import ZoneMethod
    from loat_graph.policy.build import PolicyConfig, build_policy
    from loat_graph.policy.checkpoint import save_checkpoint

    script = load_script("locate_auc")
    out = {}
    for prior in ("room", "pose_model"):
        cfg = RunConfig(policy=PolicyConfig(locate_head=True), target_prior=prior)
        model = build_policy(cfg.policy)
        arch = ZoneMethod.architecture(ZoneMethod.__new__(ZoneMethod), model)
        ck = save_checkpoint(tmp_path / f"{prior}.pt", model, arch, cfg.to_dict(), {})
        f = tmp_path / f"{prior}.json"
        assert script.main(["--checkpoint", str(ck), "--limit", "40", "--json", str(f)]) == 0
        out[prior] = json.loads(f.read_text())
    assert out["pose_model"]["target_prior"] == "pose_model"
    assert out["pose_model"]["potential_model"] == out["room"]["potential_model"]


def test_belief_ceiling_blends_the_truth_into_the_potential_agent(tmp_path):
    """scripts/belief_ceiling.py: w = 0 is ``agent=potential`` itself (the same outcomes as
    loat-eval's agent); its labels are the first decisions' ground truth as locate_auc.py reads
    it (``ZoneTables.located``); w = 1 ranks the valid zones by that truth (AUC 1) and finds the
    target with fewer actions."""
    from hydra.utils import instantiate

    from loat_graph.conf.schema import compose

    script = load_script("belief_ceiling")
    out = tmp_path / "b.json"
    args = ["--limit", "40", "--weights", "0", "1", "--json", str(out)]
    assert script.main(args) == 0
    rows = {r["weight"]: r for r in json.loads(out.read_text())["rows"]}
    episodes = load_episodes(suite_episode_file("small", "val"))[:40]
    agent = instantiate(compose("eval", ["agent=potential"]).agent)
    ref = summarize(run_episodes(agent, episodes, progress=False), n_boot=0)
    assert rows[0.0]["spl"] == pytest.approx(ref["spl"]) and rows[0.0]["n"] == 40
    assert rows[0.0]["auc"] < 0.95
    assert rows[1.0]["auc"] == 1.0 and rows[1.0]["mean_episode_auc"] == 1.0
    assert rows[1.0]["spl"] > rows[0.0]["spl"]
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.policy.vec_zone_env import ZoneTables
    from loat_graph.sim.world import load_world

    worlds = [load_world(n) for n in sorted({e.scene for e in episodes})]
    batch, labels = load_script("locate_auc").first_decisions(
        episodes, ZoneTables(worlds, SceneGraphs())
    )
    valid = batch.valid.numpy()
    for w in (0.0, 1.0):
        assert rows[w]["zones_labelled"] == valid.sum()
        assert rows[w]["positive_share"] == pytest.approx(labels[valid].mean())
    with pytest.raises(ValueError, match="weight"):
        script.BlendedBelief(agent, 1.5)


def test_val_references_measure_the_rules_on_the_zones_asked_for():
    """scripts/val_references.py --zones: the rules are built on those zone graphs (the default
    ones without it), so a reference and a policy trained with ``zones.n_zones=K`` compare."""
    script = load_script("val_references")
    agent = script.training_free_agent("llm_greedy_weighted", ["n_zones=12"])
    assert agent.graphs.settings.n_zones == 12
    assert script.training_free_agent("llm_greedy_weighted").graphs.settings.n_zones == 8


def test_belief_ceiling_walks_can_end_where_the_target_is_seen(tmp_path):
    """--walk-to-target (privileged): a zone's walk field is 0 exactly at its poses that see
    the target (where it has some; else the anchor's field), and on the same episodes the agent
    that knows the zones and walks there beats the one that walks to the fixed anchors."""
    from loat_graph.policy.zone_env import ZoneNavEnv
    from loat_graph.sim.env import GridNavEnv
    from loat_graph.sim.world import load_world

    script = load_script("belief_ceiling")
    ep = load_episodes(suite_episode_file("small", "val"))[0]
    world = load_world(ep.scene)
    env = GridNavEnv(world, ep.target, ep.start, seed=0)
    env.reset()
    graphs = script.instantiate(script.compose("eval", ["agent=potential"]).agent).graphs
    zenv = ZoneNavEnv(*graphs.get(ep.scene))
    zenv.reset(env)
    rules = script.target_walk_rules(zenv)
    for z in range(rules.graph.n_zones):
        sees = env.goal & (rules.graph.pose_zone == z)
        want = sees if sees.any() else zenv.rules.anchor_dist[z] == 0
        assert np.array_equal(rules.anchor_dist[z] == 0, want), z
    rows = {}
    for walk in (False, True):
        out = load_script("belief_ceiling")
        args = ["--limit", "40", "--weights", "0.5"] + (["--walk-to-target"] if walk else [])
        path = tmp_path / f"walk_{walk}.json"
        assert out.main([*args, "--json", str(path)]) == 0
        doc = json.loads(path.read_text())
        assert doc["walk_to_target"] == walk and doc["overrides"] == []  # the run's settings
        rows[walk] = doc["rows"][0]
    assert rows[True]["spl"] > rows[False]["spl"]


@pytest.mark.slow
def test_walk_goals_end_each_walk_at_the_pose_models_best_pose(tmp_path):
    """``walk_goal=pose_model``: a zone's walk field is 0 exactly at the zone's pose of highest
    predicted probability (the shipped pose model on the map's views), not always the anchor;
    scripts/walk_goals.py's anchor rows are loat-eval's own outcomes and its predicted rows
    loat-eval's with ``walk_goal=pose_model``."""
    from hydra.utils import instantiate

    from loat_graph.baselines.pose_belief import load_pose_models, pose_probabilities, pose_views
    from loat_graph.conf.schema import compose
    from loat_graph.policy.zone_env import ZoneNavEnv
    from loat_graph.sim.env import GridNavEnv
    from loat_graph.sim.world import load_world

    script = load_script("walk_goals")
    ep = load_episodes(suite_episode_file("small", "val"))[0]
    world = load_world(ep.scene)
    env = GridNavEnv(world, ep.target, ep.start, seed=0)
    env.reset()
    agent = instantiate(compose("eval", ["agent=potential"]).agent)
    g, room = agent.graphs.get(ep.scene)
    zenv = ZoneNavEnv(g, room, walks=agent.graphs.scene_walks(ep.scene, "pose_model"))
    zenv.reset(env)
    model = load_pose_models().for_scene(ep.scene)[0]
    p = pose_probabilities(model, g, room, pose_views(g, world), [env.target_idx])[0]
    moved = 0
    for z in range(g.n_zones):
        at = np.flatnonzero(zenv.rules.anchor_dist[z] == 0)
        members = g.pose_zone == z
        assert len(at) == 1 and members[at[0]], z
        assert p[at[0]] == p[members].max(), z
        moved += at[0] != g.anchor_pose[z]
    assert moved > 0  # the goals are not simply the anchors
    out = tmp_path / "w.json"
    args = ["--limit", "40", "--agents", "potential", "potential_pose"]
    assert script.main([*args, "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    rows = {(r["agent"], r["walks"]): r for r in doc["rows"]}
    episodes = load_episodes(suite_episode_file("small", "val"))[:40]
    for name in ("potential", "potential_pose"):
        for walks, goal in (("anchor", []), ("predicted", ["walk_goal=pose_model"])):
            cfg = compose("eval", [f"agent={name}", *goal])
            ref = instantiate(cfg.agent)
            ref.walk_goal = cfg.walk_goal or "anchor"
            want = summarize(run_episodes(ref, episodes, progress=False), n_boot=0)
            assert rows[name, walks]["spl"] == pytest.approx(want["spl"]), (name, walks)
    assert rows["potential", "predicted"]["spl"] != rows["potential", "anchor"]["spl"]
    b = doc["beliefs"]
    assert 0.0 <= b["hit_anchor"] <= 1.0 and 0.0 <= b["hit_predicted"] <= 1.0
    assert 0.5 < b["auc_pose_model"] <= 1.0


def test_paired_test_compares_groups_episode_by_episode(tmp_path):
    """scripts/paired_test.py: a group's summary is the study's seed summary of its sources'
    own outcomes (a run folder's best.pt, a loat-eval agent), and the difference with the first
    group is the mean of the per-episode SPL differences."""
    import shutil

    from hydra.utils import instantiate

    from loat_graph.a3c.method import load_agent
    from loat_graph.conf.schema import compose

    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(data_dir() / "checkpoints" / "hoz.pt", run / "best.pt")
    out = tmp_path / "p.json"
    args = ["--limit", "30", "--n-boot", "50", "--json", str(out)]
    groups = [f"hoz={run}", "potential=agent:potential"]
    assert load_script("paired_test").main([*args, *groups]) == 0
    doc = json.loads(out.read_text())
    episodes = load_episodes(suite_episode_file("small", "test"))[:30]
    hoz = run_episodes(load_agent(run / "best.pt"), episodes, progress=False)
    pot = run_episodes(
        instantiate(compose("eval", ["agent=potential"]).agent), episodes, progress=False
    )
    assert doc["summary"]["hoz"]["all"]["spl"] == pytest.approx(np.mean([r.spl for r in hoz]))
    assert doc["summary"]["potential"]["all"]["n"] == 30
    diff = np.mean([a.spl - b.spl for a, b in zip(hoz, pot, strict=True)])
    assert doc["vs_first"]["potential"]["all"]["spl"] == pytest.approx(diff)
    assert not (run / "test_small.json").exists()  # a limited evaluation is not kept
    with pytest.raises(SystemExit, match="no best.pt"):
        load_script("paired_test").main(["--limit", "3", f"x={tmp_path / 'none'}"])
    # an agent source with loat-eval overrides: the walk goals and the zone settings reach it
    script = load_script("paired_test")
    agent = script.eval_agent(
        "potential_pose", ["walk_goal=pose_model", "agent.settings.n_zones=12"]
    )
    assert agent.walk_goal == "pose_model" and agent.graphs.settings.n_zones == 12
    with pytest.raises(SystemExit, match=r"expected agent:NAME\[\+KEY=VALUE"):
        script.main(["--limit", "3", "x=agent:potential+walk_goal"])


def test_paired_test_scores_the_untrained_policy_of_a_runs_settings_and_seed(tmp_path):
    """``untrained:RUN``: the freshly initialised policy of the run folder's config.json (its
    settings, weights drawn from its seed), written once under ``--cache``; another seed is
    another policy, and a folder without config.json is refused."""
    import torch

    from loat_graph.a3c.config import RunConfig
    from loat_graph.policy.build import PolicyConfig
    from loat_graph.policy.checkpoint import read_checkpoint

    script = load_script("paired_test")
    cks = []
    for seed in (3, 3, 4):
        cfg = RunConfig(
            name="u", seed=seed, policy=PolicyConfig(affinity="none", target_blind=True)
        )
        run = tmp_path / f"run{len(cks)}"
        run.mkdir()
        (run / "config.json").write_text(json.dumps(cfg.to_dict()))
        cks.append(script.untrained_of(run, tmp_path / "cache"))
    weights = [read_checkpoint(ck)["model"]["actor.0.weight"] for ck in cks]
    assert torch.equal(weights[0], weights[1]) and not torch.equal(weights[0], weights[2])
    agent = load_agent(cks[0])
    assert agent.policy.target_blind and agent.policy.affinity_mode == "none"
    out = tmp_path / "u.json"
    assert (
        script.main(["--limit", "3", "--n-boot", "20", "--json", str(out), f"u=untrained:{run}"])
        == 0
    )
    episodes = load_episodes(suite_episode_file("small", "test"))[:3]
    direct = run_episodes(load_agent(cks[2]), episodes, progress=False)
    spl = json.loads(out.read_text())["summary"]["u"]["all"]["spl"]
    assert spl == pytest.approx(np.mean([r.spl for r in direct]))
    with pytest.raises(SystemExit, match="no config.json"):
        script.main(["--limit", "3", f"u=untrained:{tmp_path}"])


def test_paired_test_marks_the_held_out_classes_of_val_episodes(tmp_path):
    """``--split val --held-out study_holdout``: val outcomes, those whose target the suite
    holds out marked unseen, so the differences come for them too (their count is the held-out
    episodes'); a held-out suite on test episodes, or one without unseen classes, is refused."""
    from loat_graph.suites import load_suite

    episodes = load_episodes(suite_episode_file("small", "val"))[:60]
    held = set(load_suite("study_holdout").unseen)
    n_held = sum(e.target in held for e in episodes)
    assert 0 < n_held < 60
    script = load_script("paired_test")
    args = ["--split", "val", "--held-out", "study_holdout", "--limit", "60", "--n-boot", "20"]
    out = tmp_path / "h.json"
    groups = ["a=agent:llm_greedy_weighted", "b=agent:nearest_unvisited"]
    assert script.main([*args, "--json", str(out), *groups]) == 0
    doc = json.loads(out.read_text())
    assert doc["split"] == "val" and set(doc["held_out"]) == held
    assert doc["vs_first"]["b"]["unseen"]["n"] == n_held
    assert doc["summary"]["b"]["per_seen"]["unseen"]["all"]["n"] == n_held
    with pytest.raises(SystemExit, match="give --split val"):
        script.main(["--held-out", "study_holdout", *groups])
    with pytest.raises(SystemExit, match="no unseen classes"):
        script.main(["--split", "val", "--held-out", "study", *groups])


def test_paired_test_reads_the_pose_models_it_is_given_and_only_with_their_runs(
    tmp_path, monkeypatch
):
    """``--pose-model FILE``: the process reads FILE's pose models (the target prior and walk
    goals of every agent and run), the result records the file's sha256, agents' outcomes are
    cached apart from the shipped models', and a run folder trained with other pose models
    (its ``pose_model.json``, or none: the shipped ones) is refused either way."""
    import shutil

    from loat_graph.baselines import pose_belief

    monkeypatch.setattr(pose_belief, "default_pose_model_path", pose_belief.default_pose_model_path)
    shipped = pose_belief.load_pose_models().digest
    full, folds_models, folds, meta = pose_belief.build_pose_models(
        epochs=1, per_scene=2, n_folds=2
    )
    model = tmp_path / "tiny.pt"
    pose_belief.save_pose_models(full, folds_models, folds, model, meta)
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(data_dir() / "checkpoints" / "hoz.pt", run / "best.pt")  # the shipped models'
    script = load_script("paired_test")
    with pytest.raises(SystemExit, match="trained reading the pose models shipped"):
        script.main(["--pose-model", str(model), "--limit", "3", f"x={run}"])
    record = script.POSE_MODEL
    assert pose_belief.load_pose_models().digest == record["sha256"] != shipped
    out, cache = tmp_path / "p.json", tmp_path / "cache"
    args = ["--pose-model", str(model), "--split", "val", "--cache", str(cache), "--n-boot", "20"]
    groups = ["a=agent:potential_pose", "b=agent:nearest_unvisited"]
    study = sys.modules["study"]  # scripts/study.py's evaluate_agent: 5 val episodes, kept
    monkeypatch.setattr(study, "load_episodes", lambda path: load_episodes(path)[:5])
    assert script.main([*args, "--json", str(out), *groups]) == 0
    assert json.loads(out.read_text())["pose_model"]["sha256"] == record["sha256"]
    assert (
        cache / f"pose_model-{record['sha256'][:16]}" / "potential_pose" / "val_small.json"
    ).exists()
    (run / "pose_model.json").write_text(json.dumps(record))
    fresh = load_script("paired_test")  # no --pose-model: the shipped models
    with pytest.raises(SystemExit, match=f"pose models {record['sha256']}"):
        fresh.main(["--limit", "3", f"x={run}"])


def test_holdout_calibration_scores_every_pair_of_the_suite_once_per_model(tmp_path):
    """scripts/holdout_calibration.py: every (val scene, eligible suite target) pair is scored
    once per pose model file, in the held-out or the trained group by the suite's rule; two
    copies of one file give the same figures."""
    import shutil

    from loat_graph.baselines.pose_belief import default_pose_model_path
    from loat_graph.scenes import load_scenes
    from loat_graph.sim.world import load_world
    from loat_graph.suites import load_suite

    copy = tmp_path / "copy.pt"
    shutil.copy(default_pose_model_path(), copy)
    out = tmp_path / "c.json"
    script = load_script("holdout_calibration")
    assert script.main(["--model", str(copy), "--scenes", "2", "--json", str(out)]) == 0
    groups = json.loads(out.read_text())["groups"]
    suite = load_suite("study_holdout")
    targets = [
        t
        for s in load_scenes(split="val")[:2]
        for t in load_world(s.name).eligible_categories()
        if t in suite.targets
    ]
    n_held = sum(t in suite.unseen for t in targets)
    assert groups["held_out/base"]["pairs"] == n_held > 0
    assert groups["trained/base"]["pairs"] == len(targets) - n_held > 0
    for g in ("held_out", "trained"):
        assert groups[f"{g}/base"] == groups[f"{g}/model"]
        assert groups[f"{g}/base"]["max"] >= groups[f"{g}/base"]["mean"] > 0
        assert 0.5 < groups[f"{g}/base"]["auc"] <= 1.0


BELIEF_BIN_GROUPS = ["a=agent:llm_greedy_weighted", "b=agent:nearest_unvisited"]


def belief_bins_of_two_rules(script, tmp_path, *extra: str) -> tuple[dict, list]:  # noqa: ANN001
    """scripts/belief_bins.py on two rules' first 60 val episodes with ``extra`` arguments: its
    JSON and those episodes."""
    out = tmp_path / "bins.json"
    args = [*extra, "--limit", "60", "--n-boot", "20", "--json", str(out)]
    assert script.main([*args, *BELIEF_BIN_GROUPS]) == 0
    return json.loads(out.read_text()), load_episodes(suite_episode_file("small", "val"))[:60]


def test_belief_bins_split_the_paired_difference_by_the_pairs_zone_auc(tmp_path):
    """scripts/belief_bins.py: every long trial whose (scene, target) pair has a zone AUC falls
    in exactly one bin, and a bin's difference is the mean per-episode SPL difference of its
    episodes (here two rules on 60 val episodes)."""
    script = load_script("belief_bins")
    doc, episodes = belief_bins_of_two_rules(script, tmp_path, "--bins", "0.8")
    pairs = {(e.scene, e.target) for e in episodes}
    auc = script.pair_values(pairs, 16)["auc"]
    ok = [e for e in episodes if e.shortest_path >= 5 and not np.isnan(auc[(e.scene, e.target)])]
    bins = doc["bins"]
    assert set(bins) <= {"[0.00, 0.80)", "[0.80, 1.00]"} and bins
    assert sum(b["long"]["n"] for b in bins.values() if "long" in b) == len(ok)
    a = run_episodes(
        load_script("paired_test").eval_agent("llm_greedy_weighted", []), episodes, progress=False
    )
    b = run_episodes(
        load_script("paired_test").eval_agent("nearest_unvisited", []), episodes, progress=False
    )
    low = [i for i, e in enumerate(episodes) if auc[(e.scene, e.target)] < 0.8]
    assert low  # the first 60 val episodes have pairs on both sides of 0.8
    diff = np.mean([a[i].spl - b[i].spl for i in low])
    assert bins["[0.00, 0.80)"]["all"]["spl"] == pytest.approx(diff)
    with pytest.raises(SystemExit, match="increasing edges"):
        script.main([*BELIEF_BIN_GROUPS, "--bins", "0.9", "0.5"])


def test_belief_bins_by_entropy_reads_the_belief_alone(tmp_path):
    """scripts/belief_bins.py --by entropy: the normalised entropy is 1 for a flat belief and 0
    for one on a single zone, every pair has one (no ground truth needed), so every long trial
    falls in a bin."""
    from loat_graph.baselines.pose_belief import load_pose_models, zone_pose_belief
    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.scenes import vocabulary
    from loat_graph.sim.world import load_world

    script = load_script("belief_bins")
    assert script.belief_entropy(np.full(16, 0.2)) == pytest.approx(1.0)
    assert script.belief_entropy(np.eye(16)[3] * 0.4) == pytest.approx(0.0)
    mid = script.belief_entropy(np.array([0.5, 0.25, 0.25, 0.0]))
    assert mid == pytest.approx(1.5 * np.log(2) / np.log(4))
    doc, episodes = belief_bins_of_two_rules(script, tmp_path, "--by", "entropy")
    n_long = sum(e.shortest_path >= 5 for e in episodes)
    assert doc["by"] == "entropy" and len(doc["bins"]) >= 2
    assert sum(b["long"]["n"] for b in doc["bins"].values() if "long" in b) == n_long
    models = load_pose_models()
    graphs = SceneGraphs(ZoneSettings(n_zones=16), use_prior=True)
    beliefs = {}
    for scene in {e.scene for e in episodes}:
        g, prior = graphs.get(scene)
        beliefs[scene] = zone_pose_belief(models.for_scene(scene)[0], g, prior, load_world(scene))
    flat = sum(
        script.belief_entropy(beliefs[e.scene][:, vocabulary().index(e.target)]) >= 0.96
        for e in episodes
        if e.shortest_path >= 5
    )
    assert 0 < flat < n_long
    assert doc["bins"]["[0.96, 1.00]"]["long"]["n"] == flat


def test_the_held_out_suite_is_the_rule_its_file_states():
    """conf/suite/study_holdout.yaml: the study's targets, and as unseen the 40 seen classes of
    ``small`` outside ``hoz22``, alphabetical, every third from the first, the first twelve."""
    from loat_graph.suites import load_suite

    small, hoz22 = load_suite("small"), load_suite("hoz22")
    pool = sorted(t for t in small.seen if t not in hoz22.targets)
    assert len(pool) == 40
    ho = load_suite("study_holdout")
    assert ho.targets == load_suite("study").targets
    assert list(ho.unseen) == pool[::3][:12]


def test_pose_screen_aggregates_each_zones_poses_as_asked():
    from types import SimpleNamespace

    from loat_graph.baselines.pose_belief import zone_means

    script = load_script("pose_screen")
    graph = SimpleNamespace(n_zones=2, n_poses=5, pose_zone=np.array([0, 1, 0, 1, 0]))
    p = np.array([[0.1, 0.9, 0.5, 0.2, 0.3], [0.0, 0.4, 0.8, 0.6, 0.7]])  # (C, P)
    np.testing.assert_allclose(script.aggregate("max")(graph, p), [[0.5, 0.9], [0.8, 0.6]])
    np.testing.assert_allclose(script.aggregate("top2")(graph, p), [[0.4, 0.55], [0.75, 0.5]])
    np.testing.assert_allclose(script.aggregate("top9")(graph, p), zone_means(graph, p))
    assert script.aggregate("mean") is zone_means
    for bad in ("top0", "median", "topx"):
        with pytest.raises(SystemExit, match="--aggregate"):
            script.aggregate(bad)


def test_zone_stats_auc_reads_the_zone_means_the_policies_read(tmp_path):
    """scripts/zone_stats_auc.py: a zone's "mean" statistic is the ``target_prior=pose_model``
    input of that zone and target (the pose model fed the room-type prior, as the package feeds
    it), the max is at least the mean, and a regression on the mean alone ranks the zones as the
    mean does (same val AUC)."""
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.scenes import load_scenes, vocabulary
    from loat_graph.sim.world import load_world

    script = load_script("zone_stats_auc")
    scene = load_scenes(split="val")[0].name
    data = script.pairs("val", SceneGraphs(), limit=1)
    graph, belief = SceneGraphs(target_prior="pose_model").get(scene)
    targets = load_world(scene).eligible_categories()
    assert len(data) == len(targets)
    zones = [z for z in range(graph.n_zones) if (graph.pose_zone == z).any()]
    for (x, y), target in zip(data, targets, strict=True):
        np.testing.assert_allclose(x[:, 0], belief[zones, vocabulary().index(target)], atol=1e-5)
        assert (x[:, 1] >= x[:, 0] - 1e-9).all() and set(np.unique(y)) <= {0.0, 1.0}
    out = tmp_path / "stats.json"
    assert script.main(["--limit-scenes", "2", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    alone = next(r for r in rows if r["features"] == ["mean"] and not r["fit"])
    fit = next(r for r in rows if r["features"] == ["mean"] and r["fit"])
    assert fit["val_auc"] == pytest.approx(alone["val_auc"])
    assert all(0.0 <= r["val_auc"] <= 1.0 for r in rows)


def test_pose_screen_trains_with_the_given_pose_models(tmp_path, monkeypatch):
    """``scripts/pose_screen.py --train --model FILE -- OVERRIDES``: loat-train runs with the
    overrides while the package reads FILE's pose models (the call into loat-train is replaced
    by one that records what it would read: a real run would first rebuild every train scene's
    beliefs), and the run folder names the file; a full-only file of ``--per-scene`` is refused
    before anything runs."""
    import torch

    from loat_graph.baselines import pose_belief
    from loat_graph.cli import train as train_cli

    script = load_script("pose_screen")
    shipped = pose_belief.load_pose_models().digest
    doc = torch.load(pose_belief.default_pose_model_path(), weights_only=True)
    doc["full"] = {k: v + 0.01 for k, v in doc["full"].items()}  # another model: another digest
    model = tmp_path / "pose400.pt"
    torch.save(doc, model)
    seen = {}

    def spy() -> None:
        seen["argv"] = list(sys.argv)
        seen["digest"] = pose_belief.load_pose_models().digest

    monkeypatch.setattr(train_cli, "main", spy)
    monkeypatch.setattr(pose_belief, "default_pose_model_path", pose_belief.default_pose_model_path)
    out = tmp_path / "run"
    argv = ["pose_screen.py", "--train", "--model", str(model), "--", "experiment=hoz"]
    monkeypatch.setattr(sys, "argv", [*argv, f"out_dir={out}"])
    assert script.main() == 0
    digest = pose_belief.load_pose_models(model).digest
    assert seen == {"argv": ["loat-train", "experiment=hoz", f"out_dir={out}"], "digest": digest}
    assert digest != shipped
    record = json.loads((out / "pose_model.json").read_text())
    assert record["sha256"] == digest and record["path"] == str(model.resolve())

    doc["meta"] = {**doc.get("meta", {}), "note": script.FULL_ONLY}
    torch.save(doc, model)
    monkeypatch.setattr(sys, "argv", [*argv, f"out_dir={tmp_path / 'run2'}"])
    with pytest.raises(SystemExit, match="in-fold"):
        script.main()
    assert not (tmp_path / "run2").exists()


def test_seed_ensemble_takes_the_argmax_of_the_members_mean_log_probabilities():
    from loat_graph.policy.model import rule_logits
    from tests.policy.test_model import make_batch, make_policy

    script = load_script("seed_ensemble")
    a, b = make_policy("none", seed=0), make_policy("ea", seed=1)
    ens = script.Ensemble([a, b])
    obs = make_batch(6)
    hidden, ha, hb = ens.initial_hidden(6), a.initial_hidden(6), b.initial_hidden(6)
    differs = False
    for _ in range(3):  # the members' LSTM states carry through the joined state
        out = ens.act(obs, hidden, True)
        oa, ob = a.act(obs, ha, True), b.act(obs, hb, True)
        mean = (torch.log_softmax(oa.logits, -1) + torch.log_softmax(ob.logits, -1)) / 2
        assert torch.equal(out.action, mean.argmax(-1))
        assert torch.allclose(out.logits, mean)
        assert torch.equal(out.hidden[0], torch.cat([oa.hidden[0], ob.hidden[0]], -1))
        assert torch.equal(out.hidden[1], torch.cat([oa.hidden[1], ob.hidden[1]], -1))
        differs |= not torch.equal(oa.action, ob.action)
        hidden, ha, hb = out.hidden, oa.hidden, ob.hidden
    assert differs  # the members disagree somewhere, so the mean decides
    valid = torch.ones(6, 4, dtype=torch.bool)
    valid[0, 1] = valid[3, 2] = False
    obs = make_batch(6, valid=valid)
    out = script.Ensemble([a, b], rule_weight=0.5).act(obs, ens.initial_hidden(6), True)
    oa, ob = a.act(obs, a.initial_hidden(6), True), b.act(obs, b.initial_hidden(6), True)
    mean = (torch.log_softmax(oa.logits, -1) + torch.log_softmax(ob.logits, -1)) / 2
    assert torch.allclose(out.logits, mean + 0.5 * rule_logits(obs))
    assert torch.equal(torch.isinf(out.logits), ~valid) and valid[range(6), out.action].all()
    with pytest.raises(ValueError, match="one hidden size"):
        script.Ensemble([a, policy_of_width(8)])


def policy_of_width(hidden: int):  # noqa: ANN201 - a ZonePolicy
    from loat_graph.policy.model import ZonePolicy
    from tests.policy.test_model import D, V

    return ZonePolicy(torch.randn(V, D), torch.eye(V), affinity="none", hidden=hidden, key_dim=8)


@pytest.mark.slow
def test_seed_ensemble_of_one_policy_twice_scores_as_the_policy(tmp_path):
    ck = str(data_dir() / "checkpoints" / "hoz.pt")
    out = tmp_path / "e.json"
    assert (
        load_script("seed_ensemble").main([ck, ck, "--val-episodes", "40", "--json", str(out)]) == 0
    )
    s = json.loads(out.read_text())
    assert s["val_episodes"] == 40
    assert s["ensemble"] == s["members"][ck]
    with pytest.raises(SystemExit, match="not found"):
        load_script("seed_ensemble").main([str(tmp_path / "none.pt")])
    savn = str(data_dir() / "checkpoints" / "savn.pt")
    with pytest.raises(SystemExit, match="not a zone policy"):
        load_script("seed_ensemble").main([savn])
    with pytest.raises(SystemExit, match="several methods"):
        load_script("seed_ensemble").main([ck, savn])


@pytest.mark.slow
def test_walk_paths_fixed_walks_are_the_packages_and_the_patch_is_undone(tmp_path):
    """scripts/walk_paths.py's ``fixed`` rows are the agent's own outcomes on the trainer's val
    episodes, its other modes change them, and the patched methods are restored after."""
    from loat_graph.a3c.config import RunConfig
    from loat_graph.a3c.trainer import validation_episodes
    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.zone_env import ZoneRules
    from loat_graph.sim import controller
    from loat_graph.sim.controller import GridController
    from loat_graph.study.methods import training_free_agent

    script = load_script("walk_paths")
    with pytest.raises(SystemExit, match="--split test needs --suite"):
        script.main(["--split", "test"])  # the trainer's episodes are val ones
    decide, go_to, greedy = ZoneRules.decide, GridController.go_to, controller.greedy_action
    out = tmp_path / "w.json"
    args = ["--val-episodes", "40", "--rules", "potential_pose", "--modes", "ties", "near"]
    assert script.main([*args, "--json", str(out)]) == 0
    assert ZoneRules.decide is decide and GridController.go_to is go_to
    assert controller.greedy_action is greedy
    rows = {r["walks"]: r for r in json.loads(out.read_text())["rows"]}
    run = RunConfig(
        suite="study",
        val_suites=("hoz22", "small"),
        val_episodes=40,
        graph=ZoneSettings(n_zones=16),
        target_prior="pose_model",
        walk_goal="pose_model",
    )
    episodes = validation_episodes(run)
    agent = training_free_agent("potential_pose", ["n_zones=16"], "pose_model")
    want = summarize(run_episodes(agent, episodes, progress=False), n_boot=0)
    assert rows["fixed"]["spl"] == pytest.approx(want["spl"])
    for mode in ("ties", "near"):
        assert rows[mode]["spl"] != rows["fixed"]["spl"], mode
        d = rows[mode]["diff"]
        assert d["n"] == 40
        assert d["mean"] == pytest.approx(rows[mode]["spl"] - rows["fixed"]["spl"])
    # One candidate per zone, its best pose: the package's walk goal, so the package's walks.
    assert script.main([*args[:4], "--modes", "near", "--candidates", "1", "--json", str(out)]) == 0
    rows = {r["walks"]: r for r in json.loads(out.read_text())["rows"]}
    assert rows["near"]["spl"] == pytest.approx(rows["fixed"]["spl"])
    assert rows["near"]["diff"]["mean"] == 0.0
