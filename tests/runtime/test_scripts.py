"""The runtime's scripts: record_trajectory.py and replay.py (--help, a record then a replay that
matches), robustness.py on two episodes, and bench.py runtime --json."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from loat_graph.paths import REPO_ROOT
from tests.scripts import load_script


@pytest.mark.parametrize("name", ["record_trajectory", "replay", "robustness"])
def test_help(name):
    p = subprocess.run(
        [sys.executable, str(REPO_ROOT / "scripts" / f"{name}.py"), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0 and "usage:" in p.stdout


@pytest.mark.slow
def test_record_then_replay_matches(untrained, tmp_path, capsys):
    ck = str(untrained["loat"])
    out = tmp_path / "traj"
    assert (
        load_script("record_trajectory").main(
            [
                "--checkpoint",
                ck,
                "--suite",
                "small",
                "--split",
                "val",
                "--limit",
                "2",
                "--detector",
                "realistic",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    files = sorted(out.glob("*.jsonl"))
    assert len(files) == 2
    summary = tmp_path / "replay.json"
    assert (
        load_script("replay").main(["--checkpoint", ck, *map(str, files), "--json", str(summary)])
        == 0
    )
    doc = json.loads(summary.read_text())
    assert doc["mismatches"] == 0 and all(r["match"] for r in doc["files"])
    assert "MISMATCH" not in capsys.readouterr().out
    # A recording whose simulator decisions differ is a mismatch: the check can fail.
    lines = files[0].read_text().splitlines()
    head = json.loads(lines[0])
    head["header"]["decisions"] = [(z + 1) % 8 for z in head["header"]["decisions"]]
    files[0].write_text("\n".join([json.dumps(head), *lines[1:]]) + "\n")
    assert load_script("replay").main(["--checkpoint", ck, str(files[0])]) == 1
    assert "MISMATCH" in capsys.readouterr().out
    assert load_script("replay").main(["--checkpoint", ck, str(tmp_path / "missing.jsonl")]) == 2


@pytest.mark.slow
def test_robustness_table_on_two_episodes(untrained, tmp_path):
    doc, js = tmp_path / "robustness.md", tmp_path / "robustness.json"
    rc = load_script("robustness").main(
        [
            "--methods",
            "nearest=agent:nearest_unvisited",
            f"untrained=checkpoint:{untrained['loat']}",
            "--limit",
            "2",
            "--n-boot",
            "20",
            "--reperception",
            "2,3,2",
            "--reperception-detectors",
            "exact",
            "realistic",
            "harsh",
            "--fresh",
            "--pair",
            "untrained,nearest",
            "--doc",
            str(doc),
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    text = doc.read_text()
    for det in ("exact", "realistic", "harsh"):
        assert f"| nearest | {det} | off | 2 |" in text
        assert f"| untrained | {det} | 2,3,2 | 2 |" in text
        assert f"| untrained - nearest | {det} | off |" in text
    rows = json.loads(js.read_text())["rows"]
    assert len(rows) == 2 * 3 * 2
    assert all("false_done_rate" in r["summary"] for r in rows)
    assert load_script("robustness").main(["--methods", "bad", "--doc", str(doc)]) == 2


@pytest.mark.slow
def test_bench_runtime_writes_latency_percentiles(tmp_path):
    out = tmp_path / "runtime.json"
    load_script("bench").main(["runtime", "--episodes", "2", "--json", str(out)])
    doc = json.loads(out.read_text())
    assert doc["bench"] == "runtime" and doc["steps"] > 0 and doc["decisions"] >= 2
    assert 0 < doc["p50_ms"] <= doc["p99_ms"] <= doc["max_ms"]
