import numpy as np
import pytest

from loat_graph.metrics import EpisodeResult, clustered_bootstrap, paired_difference, spl, summarize


def ep(i, success, L, steps, room="kitchen", scene="FloorPlan1", seen=True):
    return EpisodeResult(f"e{i}", scene, room, "Mug", seen, L, success, steps)


def test_spl_edge_cases():
    assert spl(True, 5, 5) == 1.0
    assert spl(True, 5, 10) == 0.5
    assert spl(False, 5, 5) == 0.0
    assert spl(True, 5, 3) == 1.0  # fewer steps than L cannot happen; clipped, never above 1
    with pytest.raises(ValueError):
        spl(True, 0, 3)


def test_summarize_all_long_room_and_seen():
    rs = [
        ep(0, True, 2, 4),
        ep(1, False, 6, 100),
        ep(2, True, 8, 8, room="bedroom", scene="FloorPlan301"),
        ep(3, True, 5, 10, seen=False),
    ]
    s = summarize(rs, n_boot=0)
    assert s["n"] == 4 and s["sr"] == 0.75 and s["spl"] == pytest.approx((0.5 + 0 + 1 + 0.5) / 4)
    assert s["n_long"] == 3 and s["sr_long"] == pytest.approx(2 / 3)
    assert s["spl_long"] == pytest.approx(0.5)
    assert s["per_room"]["bedroom"]["sr"] == 1.0 and s["per_room"]["kitchen"]["n"] == 3
    assert s["per_seen"]["unseen"]["n"] == 1
    empty = summarize([], n_boot=0)
    assert empty["n"] == 0 and empty["sr"] is None


def test_clustered_bootstrap_is_wider_than_naive_when_scenes_differ():
    rng = np.random.default_rng(0)
    vals, rooms, scenes = [], [], []
    for s, p in enumerate([0.1, 0.9, 0.2, 0.8, 0.5]):
        for _ in range(100):
            vals.append(float(rng.random() < p))
            rooms.append("kitchen")
            scenes.append(f"s{s}")
    lo, hi = clustered_bootstrap(np.array(vals), rooms, scenes, n_boot=500)
    naive = clustered_bootstrap(
        np.array(vals), rooms, [f"x{i}" for i in range(len(vals))], n_boot=500
    )
    assert lo < np.mean(vals) < hi
    assert (hi - lo) > 2 * (naive[1] - naive[0])
    const = clustered_bootstrap(np.ones(10), ["a"] * 10, ["s"] * 10, n_boot=50)
    assert const == (1.0, 1.0)


def test_paired_difference_needs_same_episodes():
    a = [ep(0, True, 5, 5), ep(1, True, 5, 10)]
    b = [ep(0, True, 5, 10), ep(1, False, 5, 10)]
    d = paired_difference(a, b, n_boot=50)
    assert d["n"] == 2 and d["mean"] == pytest.approx((0.5 + 0.5) / 2)
    with pytest.raises(ValueError, match="same episodes"):
        paired_difference(a, b[:1])


def test_single_scene_group_still_resamples_episodes_and_empty_subsets_are_none():
    vals = np.array([0.0, 1.0] * 20)
    lo, hi = clustered_bootstrap(vals, ["bath"] * 40, ["FloorPlan401"] * 40, n_boot=200)
    assert lo < 0.5 < hi
    assert np.isnan(clustered_bootstrap(np.array([]), [], [])).all()  # no episodes, no interval
    short = [ep(0, True, 2, 2), ep(1, False, 3, 100)]
    assert paired_difference(short, short, long_only=True, n_boot=10) == {
        "n": 0,
        "mean": None,
        "ci": None,
    }
    s = summarize(short, n_boot=0)
    assert s["n_long"] == 0 and s["sr_long"] is None and s["spl_long"] is None
    assert set(s["per_seen"]) == {"seen"}
