"""A hand-built corridor scene: 6 x 2 cells (0.25 m), a Fridge beyond the left end, a Sink and an
Apple beyond the right end."""

from __future__ import annotations

import numpy as np
import pytest

from loat_graph.scenes import ObjectInstance, Scene
from loat_graph.sim.world import World, make_world

VOCAB = ("Apple", "Fridge", "Sink", "Toaster")


def corridor_scene(
    name: str = "Corridor", split: str = "train", room_type: str = "kitchen", mirror: bool = False
) -> Scene:
    """``mirror`` swaps the ends: the Fridge beyond the right end, Sink and Apple the left."""
    cells = np.array([(x, z) for x in range(6) for z in range(2)])
    fridge_x, sink_x = (1.85, -0.6) if mirror else (-0.6, 1.85)
    objects = (
        ObjectInstance(
            id="Fridge|1",
            type="Fridge",
            position=(fridge_x, 0.9, 0.125),
            aabb_center=(fridge_x, 0.9, 0.125),
            aabb_size=(0.5, 1.8, 0.5),
        ),
        ObjectInstance(
            id="Sink|1",
            type="Sink",
            position=(sink_x, 0.9, 0.125),
            aabb_center=(sink_x, 0.9, 0.125),
            aabb_size=(0.5, 0.2, 0.5),
        ),
        ObjectInstance(
            id="Apple|1",
            type="Apple",
            position=(sink_x, 0.95, 0.125),
            aabb_center=(sink_x, 0.95, 0.125),
            aabb_size=(0.1, 0.1, 0.1),
            pickupable=True,
        ),
    )
    return Scene(name=name, room_type=room_type, split=split, reachable=cells, objects=objects)


def corridor_world(**kwargs: object) -> World:
    return make_world(corridor_scene(**kwargs), vocab=VOCAB, use_cache=False)


@pytest.fixture(scope="session")
def world() -> World:
    return corridor_world()
