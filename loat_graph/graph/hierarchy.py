"""The object -> zone -> room -> scene hierarchy: networkx (the source of truth) and PyG views.

Node ids: ``scene/<name>``, ``room/<name>``, ``zone/<k>``, ``object/<Category>``. Edges of kind
``contains`` go down the hierarchy (scene -> room -> zone -> object); edges of kind ``near`` join
every ordered pair of distinct zones and carry the HOZ proximity weight and the anchor-to-anchor
path length (which need not be symmetric).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import torch
from torch_geometric.data import Data, HeteroData

from loat_graph.graph.zones import FORMAT, FORMAT_VERSION, ZoneGraph


def zone_node(k: int) -> str:
    return f"zone/{k}"


def object_node(category: str) -> str:
    return f"object/{category}"


def to_networkx(graph: ZoneGraph) -> nx.DiGraph:
    """The hierarchy as a directed graph; every attribute is a plain Python value (JSON-ready)."""
    g = nx.DiGraph(
        format=FORMAT,
        version=FORMAT_VERSION,
        scene=graph.scene,
        room_type=graph.room_type,
        split=graph.split,
        n_zones=graph.n_zones,
        vocab=list(graph.vocab),
        grid_size=graph.grid_size,
        cells=graph.cells.tolist(),
        n_poses=graph.n_poses,
        recorded=[c for c, r in zip(graph.vocab, graph.recorded, strict=True) if r],
        settings=graph.settings,
    )
    scene, room = f"scene/{graph.scene}", f"room/{graph.scene}"
    g.add_node(scene, kind="scene", name=graph.scene)
    g.add_node(room, kind="room", room_type=graph.room_type)
    g.add_edge(scene, room, kind="contains")
    for k in range(graph.n_zones):
        g.add_node(
            zone_node(k),
            kind="zone",
            index=k,
            features=[float(v) for v in graph.features[k]],
            full_features=[float(v) for v in graph.full_features[k]],
            centroid=[float(v) for v in graph.centroid[k]],
            anchor_pose=int(graph.anchor_pose[k]),
            poses=graph.members(k).tolist(),
        )
        g.add_edge(room, zone_node(k), kind="contains")
    for i in range(graph.n_zones):
        for j in range(graph.n_zones):
            if i != j:
                g.add_edge(
                    zone_node(i),
                    zone_node(j),
                    kind="near",
                    proximity=float(graph.proximity[i, j]),
                    path_length=int(graph.path_length[i, j]),
                )
    for cat, k in graph.object_zone.items():
        c = graph.vocab.index(cat)
        freq = float(graph.features[k, c])
        g.add_node(
            object_node(cat), kind="object", category=cat, vocab_index=c, zone=k, frequency=freq
        )
        g.add_edge(zone_node(k), object_node(cat), kind="contains", frequency=freq)
    return g


def from_networkx(g: nx.DiGraph, where: str = "graph") -> ZoneGraph:
    """Rebuild a :class:`ZoneGraph` from :func:`to_networkx`'s graph (``where`` names it in
    errors, e.g. the file it was read from)."""
    meta = g.graph
    if meta.get("format") != FORMAT:
        raise ValueError(
            f"{where}: not a zone graph (format {meta.get('format')!r}, expected {FORMAT!r})"
        )
    if meta.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{where}: zone graph format version {meta.get('version')!r}, this "
            f"loat_graph reads version {FORMAT_VERSION}; rebuild it with "
            "loat-build-graphs"
        )
    vocab, k, n_poses = tuple(meta["vocab"]), int(meta["n_zones"]), int(meta["n_poses"])
    zones = [g.nodes[zone_node(i)] for i in range(k)]
    pose_zone = np.full(n_poses, -1, dtype=np.int64)
    for i, z in enumerate(zones):
        pose_zone[np.asarray(z["poses"], dtype=np.int64)] = i
    if (pose_zone < 0).any():
        raise ValueError(f"{where}: {int((pose_zone < 0).sum())} poses belong to no zone")
    proximity, path = np.eye(k), np.zeros((k, k), dtype=np.int64)
    for i in range(k):
        for j in range(k):
            if i != j:
                e = g.edges[zone_node(i), zone_node(j)]
                proximity[i, j], path[i, j] = e["proximity"], e["path_length"]
    recorded = set(meta["recorded"])
    object_zone = {
        d["category"]: int(d["zone"]) for _, d in g.nodes(data=True) if d.get("kind") == "object"
    }
    return ZoneGraph(
        scene=meta["scene"],
        room_type=meta["room_type"],
        split=meta["split"],
        n_zones=k,
        vocab=vocab,
        cells=np.asarray(meta["cells"], dtype=np.int64).reshape(-1, 2),
        grid_size=float(meta["grid_size"]),
        pose_zone=pose_zone,
        recorded=np.array([c in recorded for c in vocab], dtype=bool),
        features=np.asarray([z["features"] for z in zones], dtype=np.float32),
        full_features=np.asarray([z["full_features"] for z in zones], dtype=np.float32),
        centroid=np.asarray([z["centroid"] for z in zones], dtype=np.float64),
        anchor_pose=np.asarray([z["anchor_pose"] for z in zones], dtype=np.int64),
        proximity=proximity,
        path_length=path,
        object_zone=object_zone,
        settings=dict(meta["settings"]),
    )


def _zone_edges(graph: ZoneGraph) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Zone pairs i != j with proximity > 0: edge_index (2, E), weight (E,), path length (E,)."""
    src, dst = np.nonzero((graph.proximity > 0) & ~np.eye(graph.n_zones, dtype=bool))
    return (
        torch.as_tensor(np.stack([src, dst]), dtype=torch.long),
        torch.as_tensor(graph.proximity[src, dst], dtype=torch.float32),
        torch.as_tensor(graph.path_length[src, dst], dtype=torch.float32),
    )


def to_zone_data(graph: ZoneGraph) -> Data:
    """Homogeneous zone-level graph for GCN-style layers.

    Shapes: x (K, V) features; edge_index (2, E) over zone pairs with proximity > 0, no self
    loops; edge_weight (E,) proximity; path_length (E,); pos (K, 2) centroids; anchor_pose (K,).
    """
    edge_index, weight, path = _zone_edges(graph)
    return Data(
        x=torch.from_numpy(graph.features.copy()),
        edge_index=edge_index,
        edge_weight=weight,
        path_length=path,
        pos=torch.as_tensor(np.array(graph.centroid), dtype=torch.float32),
        anchor_pose=torch.as_tensor(np.array(graph.anchor_pose), dtype=torch.long),
        scene=graph.scene,
        num_nodes=graph.n_zones,
    )


def to_hetero_data(graph: ZoneGraph) -> HeteroData:
    """The hierarchy as PyG ``HeteroData`` with node types ``object``, ``zone``, ``room``.

    Node ids are kept: zone i is row i; object row j is category ``data['object'].names[j]``
    (vocabulary index ``data['object'].category[j]``), in :func:`to_networkx`'s order.

    Shapes: zone.x (K, V); object.x (O, V) one-hot; room.x (1, V) share of poses recording each
    category; ('zone', 'near', 'zone') as :func:`to_zone_data`; ('object', 'in', 'zone'),
    ('zone', 'in', 'room') and their reverses ``has``.
    """
    data = HeteroData()
    data.scene, data.room_type, data.vocab = graph.scene, graph.room_type, list(graph.vocab)
    k, v = graph.n_zones, len(graph.vocab)
    data["zone"].x = torch.from_numpy(graph.features.copy())
    data["zone"].pos = torch.as_tensor(np.array(graph.centroid), dtype=torch.float32)
    data["zone"].anchor_pose = torch.as_tensor(np.array(graph.anchor_pose), dtype=torch.long)
    names = list(graph.object_zone)
    cat = torch.as_tensor([graph.vocab.index(c) for c in names], dtype=torch.long)
    obj_zone = torch.as_tensor([graph.object_zone[c] for c in names], dtype=torch.long)
    data["object"].x = torch.nn.functional.one_hot(cat, v).float() if names else torch.zeros(0, v)
    data["object"].category, data["object"].names = cat, names
    share = torch.as_tensor(np.array(graph.share), dtype=torch.float32)
    data["room"].x = (share[:, None] * data["zone"].x).sum(0, keepdim=True)
    edge_index, weight, path = _zone_edges(graph)
    near = data["zone", "near", "zone"]
    near.edge_index, near.edge_weight, near.path_length = edge_index, weight, path
    obj = torch.arange(len(names), dtype=torch.long)
    data["object", "in", "zone"].edge_index = torch.stack([obj, obj_zone])
    data["zone", "has", "object"].edge_index = torch.stack([obj_zone, obj])
    zones = torch.arange(k, dtype=torch.long)
    data["zone", "in", "room"].edge_index = torch.stack([zones, torch.zeros(k, dtype=torch.long)])
    data["room", "has", "zone"].edge_index = torch.stack([torch.zeros(k, dtype=torch.long), zones])
    return data
