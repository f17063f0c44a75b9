"""loat_graph: LOAT object affinities on HOZ-style zone-graph policies, on a real iTHOR grid benchmark."""

__version__ = "0.1.0"
