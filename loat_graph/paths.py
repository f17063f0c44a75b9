"""Where the package's data, configs and caches live (overridable by environment variables).

Everything the package needs at run time travels inside it (``loat_graph/data``: scenes,
episodes, relevance table, embedding cache, released checkpoints; ``loat_graph/conf``: the Hydra
configs), found with :mod:`importlib.resources`, so an installed wheel works from any directory.
Derived, rebuildable caches go to ``$LOAT_GRAPH_CACHE`` (default ``$XDG_CACHE_HOME/loat_graph``,
i.e. ``~/.cache/loat_graph``).
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

#: The installed package's folder (``.../site-packages/loat_graph`` or the checkout's).
PACKAGE_ROOT = Path(str(files("loat_graph")))
#: The checkout's root when running from a source tree (scripts, docs and runs live there);
#: for an installed wheel this is just the parent of the package folder.
REPO_ROOT = PACKAGE_ROOT.parent


def data_dir() -> Path:
    """Shipped data (scenes, episodes, relevance table, checkpoints); ``LOAT_GRAPH_DATA`` overrides.

    The scene file alone can also be chosen per command (``scenes=FILE``); that setting wins over
    this folder's ``scenes/ithor.json.gz`` (:func:`loat_graph.scenes.default_scene_file`)."""
    return Path(os.environ.get("LOAT_GRAPH_DATA", PACKAGE_ROOT / "data"))


def conf_dir() -> Path:
    """The package's Hydra configs (``loat_graph/conf``)."""
    return PACKAGE_ROOT / "conf"


def cache_dir() -> Path:
    """Derived, rebuildable artifacts (visibility tables, priors); ``LOAT_GRAPH_CACHE`` overrides."""
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "loat_graph"
    path = Path(os.environ.get("LOAT_GRAPH_CACHE", default))
    path.mkdir(parents=True, exist_ok=True)
    return path


def shared_dir() -> Path | None:
    """The read-only reference data beside the checkout, if present (tests and reports only)."""
    path = Path(os.environ.get("LOAT_GRAPH_SHARED", REPO_ROOT.parent / "shared"))
    return path if path.is_dir() else None
