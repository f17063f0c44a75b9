"""Zone graphs and matched room-type priors for the scenes an agent runs in, built once per
process (priors from training scenes only, cached on disk keyed by a digest of their inputs),
or read from a ``loat-build-graphs`` folder (``graphs=DIR``, :func:`use_graphs`)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from loat_graph.graph import (
    FORMAT_VERSION,
    ZoneGraph,
    ZoneSettings,
    build_zone_graph,
    load_graph,
    settings_digest,
    settings_record,
)
from loat_graph.graph.prior import (
    build_room_priors,
    load_priors,
    match_to_prior,
    priors_cache_key,
    save_priors,
)
from loat_graph.io import check_format, read_json
from loat_graph.paths import cache_dir
from loat_graph.policy.walks import BELIEF_WALKS, WALK_GOALS, SceneWalks
from loat_graph.scenes import (
    default_scene_file,
    get_scene,
    load_scenes,
    scene_file_digest,
    vocabulary,
)
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import World, load_world

log = logging.getLogger(__name__)

#: ``summary.json``'s format, written by ``loat-build-graphs``.
BUILD_FORMAT = "loat_graph.graph_build"
#: what ``SceneGraphs`` returns as the zones' target prior (``target_prior``).
TARGET_PRIORS = ("room", "pose_model")


@dataclass(frozen=True)
class PrebuiltGraphs:
    """A folder written by ``loat-build-graphs`` (``graphs/<scene>.json``, ``summary.json``),
    checked against the scene file in use when opened (:func:`open_graph_dir`)."""

    root: Path
    summary: dict

    @property
    def settings_digest(self) -> str:
        return str(self.summary["settings_digest"])

    def check_settings(self, settings: ZoneSettings, detector: DetectorConfig) -> None:
        """Refuse a folder built with other zone-graph settings (or another detector)."""
        want = settings_record(settings, detector)
        if settings_digest(settings, detector) == self.settings_digest:
            return
        have = self.summary.get("zone_settings") or {}
        diff = [
            f"{k}={have.get(k)!r} there, {want[k]!r} here"
            for k in sorted(want)
            if have.get(k) != want[k]
        ]
        raise ValueError(
            f"graphs={self.root}: built with other zone-graph settings than this run's "
            f"({'; '.join(diff) or 'settings digest differs'}); rebuild them with "
            "loat-build-graphs and the run's settings, or drop graphs="
        )

    def load(self, scene: str, settings: ZoneSettings, detector: DetectorConfig) -> ZoneGraph:
        """The graph of ``scene``, refused unless it was built with ``settings`` and
        ``detector`` from the scene file in use's version of the scene."""
        self.check_settings(settings, detector)
        path = self.root / "graphs" / f"{scene}.json"
        if not path.exists():
            raise FileNotFoundError(
                f"graphs={self.root}: no zone graph of scene {scene} ({path}); build it with "
                f"loat-build-graphs (names=[{scene},...] or all scenes), or drop graphs="
            )
        graph = load_graph(path)
        digest = get_scene(scene).digest()
        if graph.settings.get("scene_digest") != digest:
            raise ValueError(
                f"graphs={self.root}: {path.name} was built from another version of scene "
                f"{scene} (scene digest {graph.settings.get('scene_digest')}, the scene file "
                f"in use gives {digest}); rebuild it with loat-build-graphs"
            )
        want = settings_record(settings, detector)
        bad = sorted(k for k in want if graph.settings.get(k) != want[k])
        if bad:
            raise ValueError(
                f"graphs={self.root}: {path.name} was built with other settings ({bad}) than "
                "its summary.json says; rebuild the folder with loat-build-graphs"
            )
        return graph


def open_graph_dir(path: str | Path) -> PrebuiltGraphs:
    """Open a ``loat-build-graphs`` folder; refuses (``ValueError`` naming the folder and the
    reason) one without a readable ``summary.json`` of this format version, one built before
    summaries recorded their digests, and one built from another scene file than the one in use
    (by the sha256 of its bytes)."""
    root = Path(path).expanduser()
    summary_path = root / "summary.json"
    if not summary_path.is_file():
        raise FileNotFoundError(
            f"graphs={path}: no {summary_path.name} there; give the out= folder of a "
            "loat-build-graphs run"
        )
    summary = check_format(
        read_json(summary_path),
        BUILD_FORMAT,
        FORMAT_VERSION,
        foreign=f"graphs={path}: {summary_path} is not a loat-build-graphs summary",
        other_version=lambda v: (
            f"graphs={path}: zone graph format version {v!r}, this loat_graph reads "
            f"{FORMAT_VERSION}; rebuild them with loat-build-graphs"
        ),
    )
    missing = [
        k for k in ("settings_digest", "scene_file_digest", "zone_settings") if k not in summary
    ]
    if missing:
        raise ValueError(
            f"graphs={path}: {summary_path.name} records no {missing} (built by an older "
            "loat-build-graphs); rebuild them with loat-build-graphs"
        )
    here = scene_file_digest()
    if summary["scene_file_digest"] != here:
        raise ValueError(
            f"graphs={path}: built from another scene file ({summary.get('scene_file')}, "
            f"sha256 {summary['scene_file_digest']}) than this run reads "
            f"({default_scene_file()}, sha256 {here}); pass the same scenes= to both commands"
        )
    return PrebuiltGraphs(root, summary)


#: The folder chosen by the running command's ``graphs=DIR`` (:func:`use_graphs`).
_PREBUILT: PrebuiltGraphs | None = None


@contextmanager
def use_graphs(
    path: str | Path | None,
    settings: ZoneSettings | None = None,
    detector: DetectorConfig | None = None,
) -> Iterator[PrebuiltGraphs | None]:
    """Within the block, every :class:`SceneGraphs` reads its zone graphs from ``path`` (a
    ``loat-build-graphs`` folder; None: build them as usual) instead of building them, and
    refuses the folder if it was built with other settings than its own. Opened (and, given
    ``settings``, checked against them) on entry, so a wrong folder fails before the run starts.
    Processes forked inside the block inherit the choice."""
    global _PREBUILT
    prebuilt = None if path in (None, "") else open_graph_dir(path)
    if prebuilt is not None and settings is not None:
        prebuilt.check_settings(settings, detector or DetectorConfig())
    before, _PREBUILT = _PREBUILT, prebuilt
    try:
        yield prebuilt
    finally:
        _PREBUILT = before


def chosen_graph_dir() -> Path | None:
    """The ``graphs=DIR`` folder of the running command (None: graphs are built), for processes
    that do not inherit this one's memory (Ray actors)."""
    return None if _PREBUILT is None else _PREBUILT.root


class SceneGraphs:
    """``get(scene)`` -> (zone graph, (K, V) room-prior features matched to its zones).

    Args:
        settings: how zone graphs are built (``conf/graph``).
        use_prior: match each scene to its room type's prior (else zeros).
        target_prior: what the returned features hold, the per-zone target prior that zone
            agents read as ``ZoneObs.prior_target`` (:meth:`target_features`): ``room``, the
            matched room-type prior's frequencies (HOZ's), or ``pose_model``, the pose model's
            zone means (:mod:`loat_graph.baselines.pose_belief`; needs ``use_prior``).
    """

    def __init__(
        self,
        settings: ZoneSettings | None = None,
        use_prior: bool = True,
        detector: DetectorConfig | None = None,
        target_prior: str = "room",
    ) -> None:
        if target_prior not in TARGET_PRIORS:
            raise ValueError(
                f"target_prior={target_prior!r}: expected one of {', '.join(TARGET_PRIORS)}"
            )
        if target_prior == "pose_model" and not use_prior:
            raise ValueError(
                "target_prior=pose_model reads the room-type prior: it needs use_prior=true"
            )
        self.settings = settings or ZoneSettings()
        self.use_prior = use_prior
        self.detector = detector
        self.target_prior = target_prior
        self._graphs: dict[str, ZoneGraph] = {}
        self._prior_feats: dict[str, np.ndarray] = {}
        self._room_feats: dict[str, np.ndarray] = {}
        self._walk_goals: dict[tuple[str, str], np.ndarray] = {}
        self._scene_walks: dict[tuple[str, str], SceneWalks] = {}
        self._priors = None

    def graph(self, scene: str) -> ZoneGraph:
        g = self._graphs.get(scene)
        if g is None:
            if _PREBUILT is not None:
                g = _PREBUILT.load(scene, self.settings, self.detector or DetectorConfig())
            else:
                world = load_world(scene, self.detector)
                g = build_zone_graph(world.scene, world, self.settings)
            self._graphs[scene] = g
        return g

    def priors(self) -> dict:
        """Room-type priors of the training scenes, from the disk cache when it was built from the
        same inputs (:func:`~loat_graph.graph.prior.priors_cache_key`: the training scenes'
        records, vocabulary, zone settings, detector, formats); a stale, unreadable or damaged
        cache file is rebuilt with one warning."""
        if self._priors is None:
            train = load_scenes(split="train")
            key = priors_cache_key(
                train, vocabulary(), self.settings, self.detector or DetectorConfig()
            )
            path = cache_dir() / "priors" / f"priors-{key[:16]}.json"
            try:
                self._priors = load_priors(path, key=key, n_zones=self.settings.n_zones)
                rooms = {s.room_type for s in train}
                if set(self._priors) != rooms:
                    raise ValueError(
                        f"{path}: priors for {sorted(self._priors)}, the training "
                        f"scenes have {sorted(rooms)}"
                    )
            except FileNotFoundError:
                self._priors = None
            except ValueError as exc:
                log.warning(
                    "priors cache %s is stale or damaged (%s); rebuilding it",
                    path,
                    str(exc).removeprefix(f"{path}: "),
                )
                self._priors = None
            if self._priors is None:
                graphs = [self.graph(s.name) for s in train]
                self._priors = build_room_priors(graphs)
                save_priors(self._priors, path, key=key)
        return self._priors

    def get(self, scene: str) -> tuple[ZoneGraph, np.ndarray]:
        g = self.graph(scene)
        if scene not in self._prior_feats:
            feats = self.room_prior(scene) if self.use_prior else np.zeros_like(g.features)
            if self.target_prior != "room":
                feats = self.target_features(g, feats, load_world(scene, self.detector))
            self._prior_feats[scene] = feats
        return g, self._prior_feats[scene]

    def room_prior(self, scene: str) -> np.ndarray:
        """(K, V) float32 the room-type prior's features matched to ``scene``'s zones, whatever
        ``target_prior`` and ``use_prior`` are (what the agents read is :meth:`get`)."""
        g = self.graph(scene)
        if scene not in self._room_feats:
            prior = self.priors()[g.room_type]
            self._room_feats[scene] = prior.features[match_to_prior(g, prior)].astype(np.float32)
        return self._room_feats[scene]

    def walk_goals(self, scene: str, walk_goal: str = "anchor") -> np.ndarray:
        """(K, V) int64 where a walk to each zone of ``scene`` ends, for every target category,
        under ``walk_goal`` (:meth:`walk_goal_table`; memoised)."""
        key = (scene, walk_goal)
        if key not in self._walk_goals:
            g = self.graph(scene)
            room = self.room_prior(scene) if walk_goal != "anchor" else None
            world = load_world(scene, self.detector) if walk_goal != "anchor" else None
            self._walk_goals[key] = self.walk_goal_table(g, room, world, walk_goal)
        return self._walk_goals[key]

    def scene_walks(self, scene: str, walk_goal: str = "anchor") -> SceneWalks:
        """``scene``'s walks to its zones for every target under ``walk_goal`` (:meth:`walks_of`;
        memoised)."""
        key = (scene, walk_goal)
        if key not in self._scene_walks:
            g = self.graph(scene)
            room = self.room_prior(scene) if walk_goal != "anchor" else None
            world = load_world(scene, self.detector)
            self._scene_walks[key] = self.walks_of(g, room, world, walk_goal)
        return self._scene_walks[key]

    def walks_of(
        self,
        graph: ZoneGraph,
        room: np.ndarray | None,
        world: World,
        walk_goal: str,
        cache: bool = True,
    ) -> SceneWalks:
        """The :class:`~loat_graph.policy.walks.SceneWalks` of ``graph`` under ``walk_goal``
        (:data:`~loat_graph.policy.walks.WALK_GOALS`), from the matched room-type prior ``room``
        (K, V) and the scene's map (``world``), as :meth:`walk_goal_table`: the one place the
        scenes here and the runtime's map get them from; ``cache``: keep tables on disk (an
        unknown ``walk_goal`` is refused by ``SceneWalks``)."""
        goals = belief = inputs = None
        if walk_goal == "pose_model":
            goals = self.walk_goal_table(graph, room, world, walk_goal, cache)
        if walk_goal in BELIEF_WALKS:
            from loat_graph.baselines.pose_belief import (
                pose_inputs_digest,
                target_pose_probabilities,
            )

            belief = target_pose_probabilities(graph, room, world)
            inputs = pose_inputs_digest(graph, room, world)[0] if cache else None
        return SceneWalks(graph, world, walk_goal, goals, belief, cache, inputs)

    def walk_goal_table(
        self,
        graph: ZoneGraph,
        room: np.ndarray | None,
        world: World | None,
        walk_goal: str,
        cache: bool = True,
    ) -> np.ndarray:
        """(K, V) int64 each zone's walk goal for every category: its anchor (``anchor``), or
        the zone's pose the pose model rates most likely to see the category from the map
        (``pose_model``, :func:`~loat_graph.baselines.pose_belief.pose_walk_goals`; reads the
        matched room-type prior ``room`` (K, V), whatever the agent's ``use_prior``: the walk
        goal is the controller's, the same for every agent). The one place the scenes here and
        the runtime's map get them from; ``cache``: keep the result on disk.
        ``pose_model_ties`` and ``near_best`` end at ``pose_model``'s goals; ``near``'s end pose
        depends on the agent's pose and has no such table (:meth:`walks_of`)."""
        if walk_goal not in WALK_GOALS:
            raise ValueError(f"walk_goal={walk_goal!r}: expected one of {', '.join(WALK_GOALS)}")
        if walk_goal == "near":
            raise ValueError(
                "walk_goal=near: the end pose depends on where the agent stands; its walks are "
                "SceneGraphs.scene_walks'"
            )
        if walk_goal == "anchor":
            v = graph.features.shape[1]
            return np.repeat(np.asarray(graph.anchor_pose, np.int64)[:, None], v, axis=1)
        from loat_graph.baselines.pose_belief import scene_pose_result

        return scene_pose_result("goals", graph, room, world, cache)

    def target_features(
        self, graph: ZoneGraph, room: np.ndarray, world: World, cache: bool = True
    ) -> np.ndarray:
        """(K, V) the target prior of ``graph``'s zones under ``target_prior``, from the room-type
        prior matched to them (``room``, (K, V)) and the scene's map (``world``: its views through
        the map prior). The one place both the scenes here and the runtime's map get it from;
        ``cache``: keep the pose model's result on disk (``cache_dir()/pose_belief``)."""
        if self.target_prior == "room":
            return room
        from loat_graph.baselines.pose_belief import scene_pose_result

        return scene_pose_result("belief", graph, room, world, cache)
