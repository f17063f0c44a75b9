"""What the offline mapping run records at each pose: the visibility table seen through a map prior.

The map prior (docs/PROTOCOL.md, "What the agent knows") decides which categories the mapping
run writes down: ``landmarks`` (non-pickupable), ``none`` or ``full``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from loat_graph.scenes import Scene, check_category
from loat_graph.sim.visibility import VisibilityTable

MAP_PRIORS = ("landmarks", "none", "full")


def map_prior_mask(vocab: Sequence[str], prior: str, scene: Scene) -> np.ndarray:
    """Categories of ``vocab`` that the mapping run of ``scene`` records under a map prior.

    Rule for ``landmarks``: a category is a landmark of the scene when the scene has at least one
    instance of it and none of its instances is ``pickupable`` (in iTHOR the flag is the same for
    every instance of a type: 62 of the 117 types are pickupable). Categories absent from the scene
    are not recordable under ``landmarks`` (there is nothing to record, and marking them would tell
    the agent that a small object is absent). ``full`` records every category, ``none`` nothing.

    Args:
        vocab: category names (V,).
        prior: ``landmarks`` | ``none`` | ``full``.
        scene: the scene whose objects decide what is pickupable.
    Returns:
        (V,) bool.
    """
    if prior not in MAP_PRIORS:
        raise ValueError(f"unknown map prior {prior!r}; expected one of {MAP_PRIORS}")
    vocab = tuple(vocab)
    if prior == "none":
        return np.zeros(len(vocab), dtype=bool)
    if prior == "full":
        return np.ones(len(vocab), dtype=bool)
    index = {c: i for i, c in enumerate(vocab)}
    present = np.zeros(len(vocab), dtype=bool)
    pickupable = np.zeros(len(vocab), dtype=bool)
    for o in scene.objects:
        i = index.get(o.type)
        if i is None:
            raise ValueError(
                f"scene {scene.name}: object {o.id} has type {o.type!r} outside the "
                f"vocabulary of {len(vocab)} categories; build the vocabulary from "
                "the same scene file (loat_graph.scenes.vocabulary)"
            )
        present[i] = True
        pickupable[i] |= o.pickupable
    return present & ~pickupable


def category_mask(vocab: Sequence[str], categories: Sequence[str] | None) -> np.ndarray:
    """(V,) bool of ``categories`` (all True when None); unknown names raise with suggestions."""
    vocab = tuple(vocab)
    if categories is None:
        return np.ones(len(vocab), dtype=bool)
    mask = np.zeros(len(vocab), dtype=bool)
    for c in categories:
        mask[vocab.index(check_category(c, vocab))] = True
    return mask


def pose_observations(visibility: VisibilityTable, recorded: np.ndarray) -> np.ndarray:
    """Multi-hot vector of recorded categories at every pose.

    .. math:: o_{p,c} = \\mathbb{1}[c \\text{ visible from } p] \\cdot r_c

    Shapes: visibility.categories (P, V), recorded (V,) -> (P, V) bool.
    """
    recorded = np.asarray(recorded, dtype=bool)
    if recorded.shape != (len(visibility.vocab),):
        raise ValueError(
            f"recorded mask has shape {recorded.shape}, expected "
            f"({len(visibility.vocab)},) for the visibility table's vocabulary"
        )
    return visibility.categories & recorded[None, :]
