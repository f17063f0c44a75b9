"""The user-data choices of a command, carried to worker processes that do not inherit them.

``scenes=FILE``, ``graphs=DIR`` and ``suite=FILE.yaml`` are process-wide choices
(:func:`loat_graph.scenes.use_scene_file`, :func:`loat_graph.policy.graphs.use_graphs`,
:func:`loat_graph.suites.register_suite`). Forked workers (``backend=local``, ``algo=a2c|ppo``)
inherit them with the parent's memory; a Ray actor is a fresh process (on another machine, in a
cluster), so the driver takes a :class:`UserData` snapshot and the actor applies it before it
builds its scenes. On a cluster the scene file and graph folder must exist at the same paths on
every machine, as the package itself must be installed there.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from loat_graph.policy.graphs import chosen_graph_dir, use_graphs
from loat_graph.scenes import chosen_scene_file, use_scene_file
from loat_graph.suites import Suite, register_suite, registered_suites


@dataclass(frozen=True)
class UserData:
    """What this process was told to read instead of the package's own data.

    Attributes:
        scene_file: the ``scenes=`` file (None: the data folder's).
        graph_dir: the ``graphs=`` folder (None: zone graphs are built).
        suites: suites registered from a user's files (``suite=FILE.yaml``, hydra.searchpath).
    """

    scene_file: Path | None = None
    graph_dir: Path | None = None
    suites: tuple[Suite, ...] = ()

    @staticmethod
    def current() -> UserData:
        """The choices in effect in this process."""
        return UserData(chosen_scene_file(), chosen_graph_dir(), registered_suites())

    @contextmanager
    def applied(self) -> Iterator[None]:
        """Within the block this process reads what the snapshot's process read (the scene file
        and graph folder are checked again on entry, as in the driver)."""
        for suite in self.suites:
            register_suite(suite)
        with use_scene_file(self.scene_file), use_graphs(self.graph_dir):  # graphs check the scenes
            yield
