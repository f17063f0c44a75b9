"""The released checkpoints (data/checkpoints, written by scripts/study.py) reproduce the
per-episode test outcomes recorded with them, so docs/results.md's released rows hold."""

import pytest

from loat_graph.a3c.method import load_agent
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.io import read_json
from loat_graph.paths import data_dir

RELEASED = sorted((data_dir() / "checkpoints").glob("*.pt"))


@pytest.mark.skipif(not RELEASED, reason="no released checkpoints in data/checkpoints")
@pytest.mark.parametrize("path", RELEASED, ids=[p.stem for p in RELEASED])
@pytest.mark.parametrize("suite", ["hoz22", "small"])
def test_released_checkpoint_reproduces_its_test_outcomes(path, suite):
    recorded = read_json(path.with_suffix(".results.json"))[suite]
    episodes = load_episodes(suite_episode_file(suite, "test"))
    by_id = {e.id: e for e in episodes}
    picks = [by_id[i] for i in recorded["ids"][::40]]  # 25 episodes spread over the list
    results = run_episodes(load_agent(path), picks, progress=False)
    index = {i: k for k, i in enumerate(recorded["ids"])}
    for r in results:
        k = index[r.id]
        assert (int(r.success), r.steps) == (recorded["success"][k], recorded["steps"][k]), r.id
