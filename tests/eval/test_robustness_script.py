"""scripts/robustness.py merges each run's rows into its JSON and the doc's table region."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "robustness.py"


@pytest.fixture(scope="module")
def robustness():
    spec = importlib.util.spec_from_file_location("robustness_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_groups_cover_the_study(robustness):
    names = [m[0] for m in robustness.expand(["all"])]
    assert names == [*robustness.RULES, *robustness.LEARNED, "oracle_zone"]
    assert all(Path(v).exists() for _, k, v in robustness.expand(["learned"]) if k == "checkpoint")
    assert robustness.expand(["hoz"])[0][1] == "checkpoint"  # a bare study name
    assert robustness.expand(["llm_greedy"]) == [("llm_greedy", "agent", "llm_greedy")]


def test_a_rule_can_take_loat_eval_overrides(robustness):
    """``NAME=agent:CONF+KEY=VALUE...``: the rule is built as loat-eval builds it with those
    overrides (zone graphs, walk goals), so it can run at a learned policy's settings; a
    malformed override is refused with the spec named."""
    spec = "pp16=agent:potential_pose+walk_goal=pose_model+agent.settings.n_zones=16"
    name, kind, value = robustness.parse_method(spec)
    assert (name, kind) == ("pp16", "agent")
    agent = robustness.make_agent(kind, value)
    assert agent.walk_goal == "pose_model" and agent.graphs.settings.n_zones == 16
    plain = robustness.make_agent(
        *robustness.parse_method("potential_pose=agent:potential_pose")[1:]
    )
    assert plain.walk_goal == "anchor" and plain.graphs.settings.n_zones == 8
    with pytest.raises(ValueError, match="pp=agent:potential_pose"):
        robustness.parse_method("pp=agent:potential_pose+walk_goal")


def test_runs_merge_into_the_json_and_the_doc(robustness, tmp_path):
    doc, out = tmp_path / "r.md", tmp_path / "r.json"
    doc.write_text(
        "# Title\n\nabove\n\n<!-- robustness.py:begin -->\nold\n<!-- robustness.py:end -->\n\n"
        "## Kept\n\nbelow\n"
    )
    common = ["--limit", "3", "--n-boot", "0", "--detectors", "exact", "realistic"]
    common += ["--doc", str(doc), "--json", str(out), "--reperception", "none"]
    assert robustness.main(["--methods", "nearest_unvisited", "--fresh", *common]) == 0
    assert robustness.main(["--methods", "random_zone", *common]) == 0
    first = json.loads(out.read_text())
    assert [(r["method"], r["detector"]) for r in first["rows"]] == [
        ("random_zone", "exact"),
        ("random_zone", "realistic"),
        ("nearest_unvisited", "exact"),
        ("nearest_unvisited", "realistic"),
    ]
    assert robustness.main(["--methods", "nearest_unvisited", *common]) == 0  # rows replaced
    again = json.loads(out.read_text())
    assert len(again["rows"]) == 4 and len(again["runs"]) == 3
    assert again["rows"][2]["episodes"] == first["rows"][2]["episodes"]
    text = doc.read_text()
    assert text.startswith("# Title\n\nabove\n") and text.endswith("## Kept\n\nbelow\n")
    assert "old" not in text and text.count("| nearest_unvisited |") == 2
    # Another setting is refused rather than mixed in.
    assert robustness.main(["--methods", "random_zone", *common[:-2], "--seed", "1"]) == 2


def test_a_batched_learned_row_is_the_agents_own(robustness, tmp_path):
    """A learned row run in the batched zone environment has the same outcomes, episode by
    episode, as the agent run episode by episode (``--no-batched``): the released policies' walk
    goals and zone graphs reach the batched tables too."""
    rows = {}
    for extra in ([], ["--no-batched"]):
        out = tmp_path / f"r{len(extra)}.json"
        args = ["--methods", "hoz", "--limit", "25", "--n-boot", "0", "--detectors", "exact"]
        args += ["--reperception", "none", "--fresh", "--json", str(out)]
        assert robustness.main([*args, "--doc", str(tmp_path / "r.md"), *extra]) == 0
        rows[len(extra)] = json.loads(out.read_text())["rows"][0]["episodes"]
    assert rows[0] == rows[1]
