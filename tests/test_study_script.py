"""scripts/study.py's arguments of the training runs: the zone policies' ``--zone-set``
settings reach all four zone methods' runs (every stage) and no low-level baseline's."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from loat_graph.paths import REPO_ROOT
from tests.scripts import load_script


def _args(**kw) -> argparse.Namespace:
    base = dict(
        val_episodes=1000,
        lowlevel_actions=1_000_000,
        lowlevel_algo="ppo",
        lowlevel_eval_every=250_000,
        lowlevel_minutes=None,
        decisions=2_000_000,
        algo="ppo",
        numerics="native",
        eval_every=250_000,
        zone_set=["algo.epochs=2"],
    )
    return argparse.Namespace(**{**base, **kw})


def test_zone_settings_reach_every_zone_stage_and_no_low_level_run(tmp_path):
    study = load_script("study")
    for method, stages in study.LEARNED.items():
        previous = None
        for experiment, share in stages:
            out = tmp_path / method / experiment
            run_args, budget = study.run_arguments(
                method, experiment, share, 0, _args(), out, previous
            )
            zone = method not in study.LOW_LEVEL
            assert ("algo.epochs=2" in run_args) == zone, (method, run_args)
            assert f"experiment={experiment}" in run_args
            if zone:
                assert f"algo.total_decisions={int(2_000_000 * share)}" in run_args
                assert budget == f"{int(2_000_000 * share):,} decisions"
            previous = out
    loat = study.run_arguments("loat", "loat_stage2", 0.25, 1, _args(), Path("b"), Path("a"))[0]
    assert "init_checkpoint=a/best.pt" in loat and "seed=1" in loat


def test_train_only_sums_each_seeds_stages_from_their_summaries(tmp_path):
    """--train-only times the study's runs: runs already in the root are not retrained, and a
    method's seconds and decisions are the sums over its stages (LOAT's two)."""
    study = load_script("study")
    for method, secs in (("hoz", [100.0]), ("loat", [150.0, 60.5])):
        for (experiment, share), sec in zip(study.LEARNED[method], secs, strict=True):
            out = tmp_path / method / "seed0" / experiment
            out.mkdir(parents=True)
            summary = {"name": method, "decisions": int(2_000_000 * share), "best_val_spl": 0.5}
            (out / "summary.json").write_text(json.dumps({**summary, "train_seconds": sec}))
    out = tmp_path / "speed.json"
    args = _args(methods=["hoz", "loat"], seeds=[0], lowlevel_seeds=[0], root=tmp_path)
    doc = study.train_only(argparse.Namespace(**vars(args), train_only=out))
    assert json.loads(out.read_text()) == doc
    assert doc["runs"]["hoz"]["seed0"]["train_seconds"] == 100.0
    loat = doc["runs"]["loat"]["seed0"]
    assert loat["train_seconds"] == 210.5 and loat["decisions"] == 2_000_000
    assert [s["train_seconds"] for s in loat["stages"]] == [150.0, 60.5]


def test_numerics_reach_every_run_low_level_and_zone():
    """``--numerics portable``: every stage of every method trains on the same kernels."""
    study = load_script("study")
    for method, stages in study.LEARNED.items():
        for experiment, share in stages:
            run_args = study.run_arguments(
                method, experiment, share, 0, _args(numerics="portable"), Path("o"), None
            )[0]
            assert "numerics=portable" in run_args, (method, run_args)


def test_a_walk_goal_zone_setting_reaches_the_rules_too():
    """``--zone-set walk_goal=pose_model``: the training-free zone agents walk to the same goals
    as the zone policies (a non-zone agent is left as it is); without it they walk to anchors."""
    study = load_script("study")
    sets = ["algo.epochs=2", "walk_goal=pose_model"]
    assert study.zone_setting(sets, "walk_goal", "anchor") == "pose_model"
    assert study.zone_setting(["algo.epochs=2"], "walk_goal", "anchor") == "anchor"
    assert study.training_free_agent("potential_pose", [], "pose_model").walk_goal == "pose_model"
    assert study.training_free_agent("potential_pose").walk_goal == "anchor"
    assert not hasattr(study.training_free_agent("random", [], "pose_model"), "walk_goal")


def test_zone_graph_settings_reach_the_rules_and_their_folders():
    """``--zone-set zones.n_zones=16``: the training-free zone agents are built on the policies'
    zone graphs (a non-zone agent is built as it is), and their results are kept in a folder of
    their own, never reused for other settings (the default folders keep their names)."""
    study = load_script("study")
    sets = ["algo.epochs=2", "zones.n_zones=16", "walk_goal=pose_model", "model.hidden=32"]
    zones = study.rule_zone_settings(sets)
    assert zones == ["n_zones=16"]
    agent = study.training_free_agent("potential_pose", zones, "pose_model")
    assert agent.graphs.settings.n_zones == 16 and agent.walk_goal == "pose_model"
    assert study.training_free_agent("potential_pose").graphs.settings.n_zones == 8
    study.training_free_agent("oracle", zones, "pose_model")  # no zone settings: built as is
    assert study.rule_folder("potential", "anchor", []) == "potential"
    assert study.rule_folder("potential", "pose_model", []) == "potential@walk_goal=pose_model"
    assert (
        study.rule_folder("potential", "pose_model", zones)
        == "potential@walk_goal=pose_model+zones.n_zones=16"
    )
    assert study.rule_folder("potential", "anchor", zones) == "potential@zones.n_zones=16"


def test_val_references_of_other_settings_are_named_and_left_out(tmp_path, capsys):
    """The curves' reference lines must come from the study's settings: a
    docs/val_references.json measured on other zones, target prior, walk goals or policy
    settings is named in a warning and left out of the report; a matching one is kept."""
    study = load_script("study")
    sets = ["algo.epochs=2", "target_prior=pose_model", "walk_goal=pose_model", "zones.n_zones=16"]
    refs = {"zones": ["n_zones=16"], "target_prior": "pose_model", "walk_goal": "pose_model"}
    assert study.reference_mismatch({**refs, "policy": []}, sets) is None
    assert "zones: []" in study.reference_mismatch({**refs, "zones": []}, sets)
    assert "walk_goal: anchor" in study.reference_mismatch(
        {k: v for k, v in refs.items() if k != "walk_goal"}, sets
    )
    assert "target_prior: pose_model (the study's: room)" in study.reference_mismatch(
        refs, ["zones.n_zones=16"]
    )
    assert "policy" in study.reference_mismatch(refs, [*sets, "model.rule_prior=1.0"])
    (tmp_path / "val_references.json").write_text(json.dumps(refs))
    assert study.references(argparse.Namespace(docs=tmp_path, zone_set=sets)) == refs
    assert study.references(argparse.Namespace(docs=tmp_path, zone_set=["algo.epochs=2"])) is None
    assert "was measured with other settings" in capsys.readouterr().err
    assert study.references(argparse.Namespace(docs=tmp_path / "none", zone_set=sets)) is None


def test_a_malformed_zone_setting_is_refused_before_training(tmp_path):
    p = subprocess.run(
        [sys.executable, "scripts/study.py", "--zone-set", "algo.epochs", "--root", str(tmp_path)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert "--zone-set 'algo.epochs': expected KEY=VALUE" in p.stderr
    assert not any(tmp_path.iterdir())


def test_committed_results_md_is_the_report_of_results_json(tmp_path):
    """docs/results.md is rendered by ``write_report`` from docs/results.json and
    docs/robustness.md, and README's headline table by ``python -m loat_graph.study.report
    docs/results.json``; editing a source without re-rendering (``write_report(json.loads(
    Path("docs/results.json").read_text()), Path("docs"))``) leaves them stale, and this goes
    red."""
    import json
    import shutil

    from loat_graph.study.report import write_report

    docs = REPO_ROOT / "docs"
    shutil.copy(docs / "robustness.md", tmp_path / "robustness.md")
    out = write_report(json.loads((docs / "results.json").read_text()), tmp_path)
    assert out.read_text() == (docs / "results.md").read_text()
    from loat_graph.study.report import readme_headline

    headline = readme_headline(json.loads((docs / "results.json").read_text())).strip()
    assert headline in (REPO_ROOT / "README.md").read_text()


def test_the_report_names_every_setting_of_the_val_references():
    """results.md's command for the curves' reference lines repeats their settings (zones,
    target prior, walk goals, policy), so it measures the same references again."""
    from loat_graph.study.report import _reference_settings

    refs = {"zones": ["n_zones=16"], "target_prior": "pose_model", "walk_goal": "pose_model"}
    line = _reference_settings({"val_references": {**refs, "policy": ["rule_prior=1.0"]}})
    assert line == (
        " --target-prior pose_model --walk-goal pose_model --zones n_zones=16"
        " --policy rule_prior=1.0"
    )
    assert _reference_settings({"val_references": {"zones": [], "policy": []}}) == ""
