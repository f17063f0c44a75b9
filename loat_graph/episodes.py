"""Evaluation episodes: deterministic stratified generation, the file format, and on-the-fly
sampling of training episodes (see docs/episodes.md)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from loat_graph.io import atomic_write_json, read_json
from loat_graph.paths import data_dir
from loat_graph.scenes import ROOM_TYPES, Pose
from loat_graph.sim.env import eligible_pairs, valid_starts
from loat_graph.sim.world import World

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
    doc = read_json(path)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path}: not a loat_graph episode file (format must be {FORMAT!r})")
    if doc.get("version") != VERSION:
        raise ValueError(
            f"{path}: episode format version {doc.get('version')!r}, expected {VERSION}"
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


def suite_episode_file(suite: str, split: str) -> Path:
    return data_dir() / "episodes" / f"{suite}_{split}.json.gz"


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
