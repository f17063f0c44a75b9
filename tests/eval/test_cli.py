import json
import subprocess
import sys

from loat_graph.episodes import generate_episodes, save_episodes
from loat_graph.sim.world import load_world


def run_eval(*overrides):
    return subprocess.run(
        [sys.executable, "-m", "loat_graph.cli.evaluate", *overrides],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_oracle_scores_one_and_writes_json(tmp_path):
    out = tmp_path / "oracle.json"
    p = run_eval(
        "agent=oracle",
        "suite=small",
        "split=test",
        "limit=120",
        "n_boot=50",
        "progress=false",
        f"output={out}",
    )
    assert p.returncode == 0, p.stderr
    assert "| OracleAgent | 120 | 100.0" in p.stdout
    res = json.loads(out.read_text())
    assert res["sr"] == 1.0 and res["spl"] == 1.0 and res["sr_long"] == 1.0
    for key in ("n", "n_long", "spl_long", "per_room", "episodes"):
        assert key in res


def test_random_on_a_users_episode_file(tmp_path):
    eps = generate_episodes([load_world("FloorPlan22")], ["Toaster"], per_room_type=10, seed=1)
    path = save_episodes(tmp_path / "mine.json", eps)
    p = run_eval("agent=random", f"episodes={path}", "n_boot=0", "progress=false")
    assert p.returncode == 0, p.stderr
    assert "| RandomAgent | 10 |" in p.stdout


def test_missing_episode_file_is_a_clear_error(tmp_path):
    p = run_eval(f"episodes={tmp_path / 'nope.json'}", "progress=false")
    assert p.returncode != 0 and "nope.json not found" in p.stderr
