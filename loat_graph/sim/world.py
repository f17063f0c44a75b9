"""A scene ready to simulate: its pose graph, visibility table and shortest-path tables."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from loat_graph.scenes import Scene, check_category, default_scene_file, load_scenes, vocabulary
from loat_graph.sim.grid import PoseGraph, build_pose_graph
from loat_graph.sim.paths import distance_to_goals, reversed_graph
from loat_graph.sim.visibility import DetectorConfig, VisibilityTable, load_visibility

#: Step limits of the protocol: 200 in living rooms, 100 elsewhere.
MAX_STEPS = {"living_room": 200}
DEFAULT_MAX_STEPS = 100


def max_steps_for(room_type: str) -> int:
    return MAX_STEPS.get(room_type, DEFAULT_MAX_STEPS)


@dataclass(frozen=True, eq=False)
class World:
    scene: Scene
    graph: PoseGraph
    visibility: VisibilityTable
    detector: DetectorConfig
    _dist: dict = field(default_factory=dict, repr=False)

    @property
    def vocab(self) -> tuple[str, ...]:
        return self.visibility.vocab

    @property
    def max_steps(self) -> int:
        return max_steps_for(self.scene.room_type)

    def eligible_categories(self) -> tuple[str, ...]:
        """Categories with an instance visible from at least one pose of the component."""
        seen = self.visibility.categories.any(0)
        return tuple(c for c, s in zip(self.vocab, seen, strict=True) if s)

    def target_index(self, category: str) -> int:
        """Vocabulary index of a target; refuses unknown categories and ones never visible here."""
        check_category(category, self.vocab)
        idx = self.vocab.index(category)
        if not self.visibility.categories[:, idx].any():
            present = any(o.type == category for o in self.scene.objects)
            why = (
                "every instance is hidden in a closed container or off the reachable grid"
                if present
                else "the scene has no instance of it"
            )
            raise ValueError(
                f"target {category!r} is not visible from any pose of scene "
                f"{self.scene.name} ({why})"
            )
        return idx

    def goal_mask(self, category: str) -> np.ndarray:
        return self.visibility.categories[:, self.target_index(category)]

    def distances(self, category: str) -> np.ndarray:
        """(P,) actions to a pose seeing ``category``, counting Done (cached)."""
        if category not in self._dist:
            self._dist[category] = distance_to_goals(
                self.graph.next_pose, self.goal_mask(category), reverse=self.reverse
            )
        return self._dist[category]

    @property
    def reverse(self):  # noqa: ANN201 - scipy sparse matrix
        rev = self._dist.get("__reverse__")
        if rev is None:
            rev = self._dist["__reverse__"] = reversed_graph(self.graph.next_pose)
        return rev


def make_world(
    scene: Scene,
    detector: DetectorConfig | None = None,
    vocab: tuple[str, ...] | None = None,
    use_cache: bool = True,
) -> World:
    detector = detector or DetectorConfig()
    graph = build_pose_graph(scene)
    vocab = vocab if vocab is not None else vocabulary()
    return World(scene, graph, load_visibility(scene, graph, vocab, detector, use_cache), detector)


def load_world(name: str, detector: DetectorConfig | None = None) -> World:
    """The world of a scene of the scene file in use (``default_scene_file()``: the committed
    iTHOR file unless ``scenes=`` or ``LOAT_GRAPH_DATA`` says otherwise), memoised per process
    and file."""
    return _load_world(name, detector, str(default_scene_file()))


@lru_cache(maxsize=256)
def _load_world(name: str, detector: DetectorConfig | None, path: str) -> World:
    return make_world(load_scenes(path, names=[name])[0], detector)
