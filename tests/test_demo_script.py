"""scripts/demo.py evaluates the training-free zone agents on the released policies' zone
graphs and walk goals (as docs/results.md does), so its table compares like with like."""

from __future__ import annotations

from loat_graph.paths import data_dir
from loat_graph.policy.checkpoint import read_checkpoint
from loat_graph.study.methods import training_free_agent
from tests.scripts import load_script


def test_the_demo_rules_read_the_released_policies_settings():
    demo = load_script("demo")
    ckpts = {p.stem: p for p in (data_dir() / "checkpoints").glob("*.pt")}
    config = read_checkpoint(ckpts["hoz"])["config"]
    zones, walk = demo.released_zone_settings(ckpts)
    assert walk == config["walk_goal"]
    agent = training_free_agent("potential_pose", zones, walk)
    assert agent.graphs.settings.n_zones == config["graph"]["n_zones"]
    assert agent.walk_goal == config["walk_goal"]
    assert demo.released_zone_settings({}) == ([], "anchor")
