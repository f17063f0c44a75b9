import numpy as np
import pytest
from conftest import corridor_world

from loat_graph.graph import (
    ZoneSettings,
    build_room_priors,
    build_zone_graph,
    fill_from_prior,
    load_priors,
    match_to_prior,
    save_priors,
)


@pytest.fixture(scope="module")
def worlds():
    return {
        "Corridor": corridor_world(),
        "Mirror": corridor_world(name="Mirror", mirror=True),
        "Valroom": corridor_world(name="Valroom", split="val", mirror=True),
    }


def graphs(worlds, **kw):
    return [build_zone_graph(w.scene, w, ZoneSettings(n_zones=2, **kw)) for w in worlds.values()]


def test_prior_matches_mirrored_zones_and_skips_val(worlds) -> None:
    corridor = build_zone_graph(
        worlds["Corridor"].scene, worlds["Corridor"], ZoneSettings(n_zones=2)
    )
    for matching in ("mean", "chain"):
        priors = build_room_priors(graphs(worlds), matching=matching)
        assert list(priors) == ["kitchen"]
        p = priors["kitchen"]
        assert p.scenes == ("Corridor", "Mirror")  # the val scene is not in the prior
        assert p.assignment["Corridor"].tolist() == [0, 1]
        assert p.assignment["Mirror"].tolist() == [1, 0]
        assert np.array_equal(p.features, corridor.full_features)
        assert np.allclose(p.proximity, [[1, 2 / 9], [2 / 9, 1]])
        assert np.allclose(p.path_length, corridor.path_length)
        assert p.share.tolist() == [0.5, 0.5]


def test_match_and_fill_from_prior(worlds) -> None:
    p = build_room_priors(graphs(worlds))["kitchen"]
    val = build_zone_graph(
        worlds["Valroom"].scene, worlds["Valroom"], ZoneSettings(n_zones=2)
    )  # landmarks: no Apple recorded
    assert match_to_prior(val, p).tolist() == [1, 0]
    filled = fill_from_prior(val, p)
    assert np.array_equal(filled[:, 0], np.array([1 / 4, 1 / 12], dtype=np.float32))  # prior
    assert np.array_equal(filled[:, 1:], val.features[:, 1:])  # the scene's own records
    none = build_zone_graph(
        worlds["Valroom"].scene, worlds["Valroom"], ZoneSettings(n_zones=2, map_prior="none")
    )
    assert match_to_prior(none, p).tolist() == [0, 1]  # documented fallback: zone shares


def test_priors_refuse_mixed_settings_and_non_train(worlds, tmp_path) -> None:
    mixed = graphs(worlds)[:1] + [
        build_zone_graph(
            worlds["Mirror"].scene,
            worlds["Mirror"],
            ZoneSettings(n_zones=2, method="hoz", map_prior="full"),
        )
    ]
    with pytest.raises(ValueError, match="different settings \\['map_prior', 'method'\\]"):
        build_room_priors(mixed)
    with pytest.raises(ValueError, match="train-split scenes only|training scenes only"):
        build_room_priors(graphs(worlds)[2:])
    priors = build_room_priors(graphs(worlds))
    back = load_priors(save_priors(priors, tmp_path / "priors.json"))
    assert np.array_equal(back["kitchen"].features, priors["kitchen"].features)
    assert back["kitchen"].assignment["Mirror"].tolist() == [1, 0]
