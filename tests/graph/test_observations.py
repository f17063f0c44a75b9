import numpy as np
import pytest
from conftest import VOCAB, corridor_scene

from loat_graph.graph import category_mask, map_prior_mask, pose_observations


def test_map_prior_masks_follow_pickupable_rule() -> None:
    scene = corridor_scene()  # Apple pickupable; Fridge, Sink not; Toaster absent
    assert map_prior_mask(VOCAB, "landmarks", scene).tolist() == [False, True, True, False]
    assert map_prior_mask(VOCAB, "full", scene).tolist() == [True] * 4
    assert map_prior_mask(VOCAB, "none", scene).tolist() == [False] * 4


def test_map_prior_rejects_unknown_prior_and_type() -> None:
    with pytest.raises(ValueError, match="unknown map prior 'all'"):
        map_prior_mask(VOCAB, "all", corridor_scene())
    with pytest.raises(ValueError, match="type 'Apple' outside the vocabulary"):
        map_prior_mask(("Fridge", "Sink"), "landmarks", corridor_scene())


def test_category_mask_names_close_matches() -> None:
    assert category_mask(VOCAB, ["Sink"]).tolist() == [False, False, True, False]
    with pytest.raises(ValueError, match="did you mean Fridge"):
        category_mask(VOCAB, ["Fridg"])


def test_pose_observations_are_masked_visibility(world) -> None:
    rec = map_prior_mask(VOCAB, "landmarks", world.scene)
    obs = pose_observations(world.visibility, rec)
    assert obs.shape == (192, 4)
    assert not obs[:, 0].any() and not obs[:, 3].any()
    assert np.array_equal(obs[:, 1:3], world.visibility.categories[:, 1:3])
    with pytest.raises(ValueError, match="expected \\(4,\\)"):
        pose_observations(world.visibility, rec[:3])
