"""Hierarchical object-to-zone graphs (HOZ) built from the observations of every pose.

See docs/graphs.md. ``build_zone_graph`` clusters a scene's poses into zones; ``to_networkx``
gives the object -> zone -> room -> scene hierarchy; ``build_room_priors`` merges training scenes
per room type; ``OnlineZoneGraph`` is the graph an agent updates during an episode.
"""

from loat_graph.graph.cluster import hoz_distance, hoz_kmeans, make_contiguous, position_kmeans
from loat_graph.graph.hierarchy import from_networkx, to_hetero_data, to_networkx, to_zone_data
from loat_graph.graph.io import graph_summary, load_graph, load_pyg, save_graph, save_pyg
from loat_graph.graph.observations import (
    MAP_PRIORS,
    category_mask,
    map_prior_mask,
    pose_observations,
)
from loat_graph.graph.online import OnlineZoneGraph
from loat_graph.graph.prior import (
    RoomPrior,
    build_room_priors,
    fill_from_prior,
    load_priors,
    match_to_prior,
    match_weights,
    merge_room,
    save_priors,
)
from loat_graph.graph.zones import (
    FORMAT_VERSION,
    METHODS,
    ZoneGraph,
    ZoneSettings,
    build_zone_graph,
    choose_anchors,
    proximity_weights,
    settings_digest,
    settings_record,
)

__all__ = [
    "FORMAT_VERSION",
    "MAP_PRIORS",
    "METHODS",
    "OnlineZoneGraph",
    "RoomPrior",
    "ZoneGraph",
    "ZoneSettings",
    "build_room_priors",
    "build_zone_graph",
    "category_mask",
    "choose_anchors",
    "fill_from_prior",
    "from_networkx",
    "graph_summary",
    "hoz_distance",
    "hoz_kmeans",
    "load_graph",
    "load_priors",
    "load_pyg",
    "make_contiguous",
    "map_prior_mask",
    "match_to_prior",
    "match_weights",
    "merge_room",
    "pose_observations",
    "position_kmeans",
    "proximity_weights",
    "save_graph",
    "save_priors",
    "save_pyg",
    "settings_digest",
    "settings_record",
    "to_hetero_data",
    "to_networkx",
    "to_zone_data",
]
