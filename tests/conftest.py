"""Shared test helpers: small hand-built scenes on which every number can be worked out."""

from __future__ import annotations

import numpy as np
import pytest

from loat_graph.conf.schema import register
from loat_graph.scenes import ObjectInstance, Scene

# Tests compose the package's configs with hydra.compose; the CLIs store the schema the YAML files
# extend at import, tests that compose without them need it too (loat_graph/conf/schema.py).
register()


def obj(type_: str, x: float, z: float, y: float = 0.5, size: float = 0.2, **kw) -> ObjectInstance:
    oid = kw.pop("id", f"{type_}|{x:+.2f}|{y:+.2f}|{z:+.2f}")
    return ObjectInstance(
        id=oid,
        type=type_,
        position=(x, y, z),
        aabb_center=(x, y, z),
        aabb_size=(size, size, size),
        **kw,
    )


def make_scene(
    cells: list[tuple[int, int]],
    objects: list[ObjectInstance],
    name: str = "Tiny1",
    room_type: str = "kitchen",
) -> Scene:
    return Scene(
        name=name,
        room_type=room_type,
        split="train",
        reachable=np.asarray(cells, dtype=np.int64),
        objects=tuple(objects),
    )


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LOAT_GRAPH_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"
