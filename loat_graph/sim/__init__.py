"""The grid simulator: pose graph, visibility detector, shortest paths, environments, controller."""
