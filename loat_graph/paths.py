"""Where the project's data and caches live (overridable by environment variables)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """Committed data (scenes, episodes, relevance table, checkpoints); ``LOAT_GRAPH_DATA`` overrides."""
    return Path(os.environ.get("LOAT_GRAPH_DATA", REPO_ROOT / "data"))


def cache_dir() -> Path:
    """Derived, rebuildable artifacts (visibility tables); ``LOAT_GRAPH_CACHE`` overrides."""
    path = Path(os.environ.get("LOAT_GRAPH_CACHE", REPO_ROOT / ".cache" / "loat_graph"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def shared_dir() -> Path | None:
    """The read-only reference data beside the checkout, if present (tests and reports only)."""
    path = Path(os.environ.get("LOAT_GRAPH_SHARED", REPO_ROOT.parent / "shared"))
    return path if path.is_dir() else None
