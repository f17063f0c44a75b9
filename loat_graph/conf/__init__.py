"""The package's Hydra configs (found by Hydra as ``pkg://loat_graph.conf``)."""
