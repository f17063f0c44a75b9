"""Zone graph files: node-link JSON (readable by networkx alone) and a ``.pt`` of the PyG data.

Both carry the format version and the settings that built them; other versions are refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import networkx as nx
import torch

from loat_graph.graph.hierarchy import from_networkx, to_hetero_data, to_networkx, to_zone_data
from loat_graph.graph.zones import FORMAT, FORMAT_VERSION, ZoneGraph
from loat_graph.io import atomic_write, atomic_write_json, read_json, read_torch


def save_graph(graph: ZoneGraph, path: str | Path) -> Path:
    """Write ``graph`` as node-link JSON (``nx.node_link_graph(doc, edges="edges")`` reads it)."""
    doc = nx.node_link_data(to_networkx(graph), edges="edges")
    return atomic_write_json(path, doc, indent=None)


def load_graph(path: str | Path) -> ZoneGraph:
    """Read a graph file written by :func:`save_graph`; refuses other formats and versions."""
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("graph"), dict):
        raise ValueError(f"{path}: not a node-link zone graph file (no 'graph' attributes)")
    meta = doc["graph"]
    if meta.get("format") != FORMAT or meta.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: zone graph format {meta.get('format')!r} version "
            f"{meta.get('version')!r}; this loat_graph reads {FORMAT!r} version "
            f"{FORMAT_VERSION}; rebuild it with loat-build-graphs"
        )
    return from_networkx(nx.node_link_graph(doc, directed=True, edges="edges"), where=str(path))


#: How :func:`save_pyg` stores the PyG objects: their ``to_dict()`` (tensors, strings, lists),
#: which ``torch.load(weights_only=True)`` reads without unpickling any class.
PYG_LAYOUT = "to_dict"


def save_pyg(graph: ZoneGraph, path: str | Path) -> Path:
    """Write ``{"format", "version", "settings", "hetero", "zone"}`` with torch, the PyG objects
    as plain dicts (:func:`load_pyg` rebuilds them)."""
    obj = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "layout": PYG_LAYOUT,
        "scene": graph.scene,
        "settings": graph.settings,
        "hetero": to_hetero_data(graph).to_dict(),
        "zone": to_zone_data(graph).to_dict(),
    }
    return atomic_write(path, lambda p: torch.save(obj, p))


def load_pyg(path: str | Path) -> dict[str, Any]:
    """Read a ``.pt`` written by :func:`save_pyg`: ``{..., "hetero": HeteroData, "zone": Data}``.

    Read with ``weights_only=True``, so a file naming code (or any class) is refused, never run;
    every unreadable or foreign file raises a one-line ``ValueError`` naming it.
    """
    from torch_geometric.data import Data, HeteroData

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    obj = read_torch(
        path,
        lambda exc: (
            f"{path}: not a readable PyG zone graph file "
            f"({'empty file' if path.stat().st_size == 0 else type(exc).__name__}); this "
            "loat_graph reads only plain-tensor files written by save_pyg; rebuild it with "
            "loat-build-graphs"
        ),
    )
    if (
        not isinstance(obj, dict)
        or obj.get("format") != FORMAT
        or obj.get("version") != FORMAT_VERSION
        or obj.get("layout") != PYG_LAYOUT
    ):
        found = (
            (obj.get("format"), obj.get("version"), obj.get("layout"))
            if isinstance(obj, dict)
            else type(obj).__name__
        )
        raise ValueError(
            f"{path}: PyG zone graph {found}; this loat_graph reads {FORMAT!r} "
            f"version {FORMAT_VERSION} layout {PYG_LAYOUT!r}; rebuild it with "
            "loat-build-graphs"
        )
    try:
        return {
            **obj,
            "hetero": HeteroData.from_dict(obj["hetero"]),
            "zone": Data.from_dict(obj["zone"]),
        }
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise ValueError(
            f"{path}: PyG zone graph file with malformed graphs ({type(exc).__name__}: "
            f"{exc}); rebuild it with loat-build-graphs"
        ) from None


def graph_summary(graph: ZoneGraph) -> dict[str, Any]:
    """Counts a user checks a build by: zones, nodes and edges of the hierarchy."""
    g = to_networkx(graph)
    kinds = [d["kind"] for _, d in g.nodes(data=True)]
    return {
        "scene": graph.scene,
        "room_type": graph.room_type,
        "split": graph.split,
        "zones": graph.n_zones,
        "objects": kinds.count("object"),
        "nodes": g.number_of_nodes(),
        "edges": g.number_of_edges(),
        "zone_edges": int((graph.proximity > 0).sum() - graph.n_zones),
        "poses": graph.n_poses,
        "recorded_categories": int(graph.recorded.sum()),
    }
