"""Evaluation episodes: deterministic stratified generation, the file format, and on-the-fly
sampling of training episodes (see docs/episodes.md)."""

from __future__ import annotations

import hashlib
import json
import logging
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from loat_graph.io import atomic_write_json, check_format, read_json
from loat_graph.paths import cache_dir, data_dir
from loat_graph.scenes import (
    ROOM_TYPES,
    Pose,
    default_scene_file,
    is_data_scene_file,
    load_scenes,
    scene_file_digest,
)
from loat_graph.sim.env import eligible_pairs, valid_starts
from loat_graph.sim.world import World, load_world
from loat_graph.suites import Suite, is_shipped, load_suite

log = logging.getLogger(__name__)

FORMAT = "loat_graph.episodes"
VERSION = 1


@dataclass(frozen=True)
class EpisodeSpec:
    """One evaluation episode. ``shortest_path`` counts the final Done (SAVN's compute_spl)."""

    id: str
    scene: str
    room_type: str
    target: str
    seen: bool
    start: Pose
    shortest_path: int


def generate_episodes(
    worlds: Sequence[World],
    targets: Sequence[str],
    unseen: Sequence[str] = (),
    per_room_type: int = 250,
    seed: int = 0,
    prefix: str = "",
) -> list[EpisodeSpec]:
    """Stratified episodes: each (scene, eligible target) pair of a room type gets as equal a
    share of the room type's ``per_room_type`` episodes as rounding allows (the remainder goes to
    a seeded random subset of pairs); starts are uniform over poses that do not see the target."""
    rng = np.random.default_rng(seed)
    episodes: list[EpisodeSpec] = []
    room_types = [r for r in ROOM_TYPES if any(w.scene.room_type == r for w in worlds)]
    room_types += sorted({w.scene.room_type for w in worlds} - set(room_types))
    for room in room_types:
        pairs = eligible_pairs([w for w in worlds if w.scene.room_type == room], targets)
        if not pairs:
            continue
        base, extra = divmod(per_room_type, len(pairs))
        shares = np.full(len(pairs), base)
        shares[rng.permutation(len(pairs))[:extra]] += 1
        for (world, target), share in zip(pairs, shares, strict=True):
            starts = valid_starts(world, target)
            if len(starts) == 0:
                continue
            dist = world.distances(target)
            for pid in rng.choice(starts, size=int(share), replace=len(starts) < share):
                episodes.append(
                    EpisodeSpec(
                        id=f"{prefix}{room}-{len(episodes):05d}",
                        scene=world.scene.name,
                        room_type=room,
                        target=target,
                        seen=target not in unseen,
                        start=world.graph.pose(int(pid)),
                        shortest_path=int(dist[pid]),
                    )
                )
    return episodes


def save_episodes(path: str | Path, episodes: Sequence[EpisodeSpec], **meta: object) -> Path:
    doc = {"format": FORMAT, "version": VERSION, **meta, "episodes": [asdict(e) for e in episodes]}
    return atomic_write_json(path, doc, indent=None)


def load_episodes(path: str | Path) -> list[EpisodeSpec]:
    """Read an episode file; errors name the file, the episode and the key."""
    path = Path(path)
    doc = check_format(
        read_json(path),
        FORMAT,
        VERSION,
        foreign=f"{path}: not a loat_graph episode file (format must be {FORMAT!r})",
        other_version=lambda v: f"{path}: episode format version {v!r}, expected {VERSION}",
    )
    if not isinstance(doc.get("episodes"), list):
        raise ValueError(f"{path}: key 'episodes' must be a list of episodes")
    out = []
    for i, e in enumerate(doc["episodes"]):
        try:
            s = e["start"]
            out.append(
                EpisodeSpec(
                    id=str(e["id"]),
                    scene=str(e["scene"]),
                    room_type=str(e["room_type"]),
                    target=str(e["target"]),
                    seen=bool(e.get("seen", True)),
                    start=Pose(float(s["x"]), float(s["z"]), int(s["rotation"]), int(s["horizon"])),
                    shortest_path=int(e["shortest_path"]),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                f"{path}: episode #{i} ({e.get('id', '?') if isinstance(e, dict) else e!r}): "
                f"missing or bad key {exc}"
            ) from None
        if out[-1].room_type not in ROOM_TYPES:
            raise ValueError(
                f"{path}: episode #{i} ({out[-1].id}): key 'room_type' is "
                f"{out[-1].room_type!r}, not a known room type {ROOM_TYPES}"
            )
    # Results are paired across methods by episode id, so an id must name one episode.
    ids = Counter(e.id for e in out)
    dup = sorted(i for i, k in ids.items() if k > 1)
    if dup:
        raise ValueError(f"{path}: duplicate episode ids {dup[:5]} (key 'id'); ids must be unique")
    return out


def committed_episode_file(suite: str, split: str) -> Path:
    """Where the data folder keeps a suite's episodes (``data/episodes/{suite}_{split}.json.gz``;
    ``LOAT_GRAPH_DATA`` moves the folder); the file may not exist."""
    return data_dir() / "episodes" / f"{suite}_{split}.json.gz"


#: Episodes generated on first use for a suite with no committed file (the protocol's generator,
#: as ``scripts/make_episodes.py``): 250 per room type, one seed per split.
GENERATED_PER_ROOM_TYPE = 250
GENERATED_SEEDS = {"val": 1001, "test": 2001}


def suite_episode_file(suite: str | Suite, split: str) -> Path:
    """The episode file of a suite's split.

    The committed file when the suite is a shipped one (same name *and* content as its
    ``conf/suite`` file), the scene file in use is the data folder's own and the file exists;
    otherwise the episodes are generated with :func:`generate_episodes` on that split's scenes of
    the scene file in use (``GENERATED_PER_ROOM_TYPE`` per room type, seed
    ``GENERATED_SEEDS[split]``, exact detector) and cached atomically under
    ``cache_dir()/episodes/``, keyed by a digest of the suite's content, the scene file's bytes,
    the split and the generator's settings; a log line says so. A suite given by name is found
    with :func:`~loat_graph.suites.load_suite` (shipped, registered or a YAML path).
    """
    if not isinstance(suite, Suite):
        suite = load_suite(suite)  # a suite registered under a shipped name is the user's
    committed = committed_episode_file(suite.name, split)
    if is_data_scene_file() and committed.exists() and is_shipped(suite):
        return committed
    return generated_episode_file(suite, split)


def generated_episode_key(suite: Suite, split: str, scene_file: str | Path | None = None) -> str:
    """The cache key of :func:`generated_episode_file`: a digest of everything the list depends
    on (suite content, scene file bytes, split, seed, episodes per room type, format)."""
    if split not in GENERATED_SEEDS:
        raise ValueError(
            f"split {split!r}: episodes are generated for {sorted(GENERATED_SEEDS)} only"
        )
    doc = {
        "suite": suite.content(),
        "scene_file": scene_file_digest(scene_file),
        "split": split,
        "seed": GENERATED_SEEDS[split],
        "per_room_type": GENERATED_PER_ROOM_TYPE,
        "format": [FORMAT, VERSION],
    }
    blob = json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def generated_episode_file(suite: Suite, split: str) -> Path:
    """The suite's generated episodes for ``split`` on the scene file in use, generated and
    cached on first use (see :func:`suite_episode_file`)."""
    key = generated_episode_key(suite, split)
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in suite.name)
    path = cache_dir() / "episodes" / f"{safe}_{split}-{key}.json.gz"
    if path.exists():
        try:
            load_episodes(path)
            return path
        except ValueError as exc:  # written atomically, so only a foreign edit gets here
            log.warning("generated episode file %s is unreadable (%s); regenerating it", path, exc)
    scene_file = default_scene_file()
    worlds = [load_world(s.name) for s in load_scenes(split=split)]
    seed = GENERATED_SEEDS[split]
    episodes = generate_episodes(
        worlds,
        list(suite.targets_for(split)),
        list(suite.unseen),
        per_room_type=GENERATED_PER_ROOM_TYPE,
        seed=seed,
    )
    if not episodes:
        raise ValueError(
            f"suite {suite.name!r}: no {split} episode can be generated on {scene_file} (no "
            f"target of {list(suite.targets_for(split))[:5]}... is visible in a {split} scene)"
        )
    save_episodes(
        path,
        episodes,
        seed=seed,
        per_room_type=GENERATED_PER_ROOM_TYPE,
        suite=suite.name,
        split=split,
        suite_content=suite.content(),
        scene_file=str(scene_file),
        scene_file_digest=scene_file_digest(scene_file),
        generated_on_first_use=True,
    )
    log.info(
        "suite %s has no committed %s episodes for %s: generated %d (seed %d, %d per room "
        "type) into %s",
        suite.name,
        split,
        scene_file,
        len(episodes),
        seed,
        GENERATED_PER_ROOM_TYPE,
        path,
    )
    return path


class EpisodeSampler:
    """Training episodes on the fly: a (scene, target) pair uniformly, then a uniform start."""

    def __init__(self, worlds: Sequence[World], targets: Sequence[str], seed: int = 0) -> None:
        self.pairs = eligible_pairs(worlds, targets)
        if not self.pairs:
            raise ValueError("no (scene, target) pair is eligible: check the scenes and targets")
        self.starts = [valid_starts(w, t) for w, t in self.pairs]
        self.rng = np.random.default_rng(seed)

    def sample(self) -> tuple[World, str, Pose]:
        i = int(self.rng.integers(len(self.pairs)))
        world, target = self.pairs[i]
        pid = int(self.rng.choice(self.starts[i]))
        return world, target, world.graph.pose(pid)
