import json

import networkx as nx
import numpy as np
import pytest
import torch

from loat_graph.graph import (
    ZoneSettings,
    build_zone_graph,
    from_networkx,
    graph_summary,
    load_graph,
    load_pyg,
    save_graph,
    save_pyg,
    to_hetero_data,
    to_networkx,
    to_zone_data,
)
from loat_graph.graph.zones import ZONE_GRAPH_ARRAYS

ARRAYS = ZONE_GRAPH_ARRAYS


def assert_same(a, b) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    for name in (
        "scene",
        "room_type",
        "split",
        "n_zones",
        "vocab",
        "grid_size",
        "object_zone",
        "settings",
    ):
        assert getattr(a, name) == getattr(b, name), name


def test_networkx_hierarchy_counts(world) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2))
    nxg = to_networkx(g)
    # scene, room, 2 zones, 2 objects; scene->room, room->zone x2, zone<->zone x2, zone->object x2
    assert nxg.number_of_nodes() == 6 and nxg.number_of_edges() == 7
    assert sorted(nxg.successors("zone/0")) == ["object/Fridge", "zone/1"]
    assert nxg.edges["zone/0", "zone/1"]["proximity"] == pytest.approx(2 / 9)
    assert nxg.nodes["object/Sink"] == {
        "kind": "object",
        "category": "Sink",
        "vocab_index": 2,
        "zone": 1,
        "frequency": pytest.approx(5 / 12),
    }
    assert graph_summary(g) == {
        "scene": "Corridor",
        "room_type": "kitchen",
        "split": "train",
        "zones": 2,
        "objects": 2,
        "nodes": 6,
        "edges": 7,
        "zone_edges": 2,
        "poses": 192,
        "recorded_categories": 2,
    }


def test_networkx_and_file_round_trip(world, tmp_path) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=3, map_prior="full"))
    assert_same(g, from_networkx(to_networkx(g)))
    path = save_graph(g, tmp_path / "corridor.json")
    assert_same(g, load_graph(path))
    # The file is plain node-link JSON: networkx alone reads it.
    plain = nx.node_link_graph(json.loads(path.read_text()), edges="edges")
    assert plain.graph["scene"] == "Corridor" and plain.number_of_nodes() == 3 + 3 + 2


def test_other_versions_are_refused(world, tmp_path) -> None:
    path = save_graph(
        build_zone_graph(world.scene, world, ZoneSettings(n_zones=2)), tmp_path / "g.json"
    )
    doc = json.loads(path.read_text())
    doc["graph"]["version"] = 99
    path.write_text(json.dumps(doc))
    with pytest.raises(
        ValueError,
        match="version 99; this loat_graph reads .* version 1; rebuild it with loat-build-graphs",
    ):
        load_graph(path)
    (tmp_path / "x.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a node-link zone graph"):
        load_graph(tmp_path / "x.json")


def test_pyg_views_keep_ids(world, tmp_path) -> None:
    g = build_zone_graph(world.scene, world, ZoneSettings(n_zones=2, map_prior="full"))
    data = to_zone_data(g)
    assert torch.equal(data.x, torch.from_numpy(g.features.copy()))
    assert data.edge_index.tolist() == [[0, 1], [1, 0]]
    assert torch.allclose(data.edge_weight, torch.tensor([2 / 9, 2 / 9]))
    het = to_hetero_data(g)
    assert het.node_types == ["zone", "object", "room"]
    assert het["object"].names == ["Apple", "Fridge", "Sink"]
    assert het["object"].category.tolist() == [0, 1, 2]
    assert het["object", "in", "zone"].edge_index.tolist() == [[0, 1, 2], [1, 0, 1]]
    assert torch.allclose(het["room"].x, torch.tensor([[1 / 6, 1 / 3, 1 / 3, 0.0]]))
    nxg = to_networkx(g)
    for o, z in het["object", "in", "zone"].edge_index.t().tolist():
        assert nxg.has_edge(f"zone/{z}", f"object/{het['object'].names[o]}")
    obj = load_pyg(save_pyg(g, tmp_path / "g.pt"))
    assert torch.equal(obj["zone"].x, data.x) and obj["settings"] == g.settings
