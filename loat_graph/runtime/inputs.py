"""What a robot gives the runtime, as frozen records, and the checks every input goes through.

Every check raises ``ValueError`` with a message that names the input (the pose, the detection
and its index, the landmark) before the navigator changes any state.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

log = logging.getLogger(__name__)

UNKNOWN_POLICIES = ("map", "refuse")


@dataclass(frozen=True)
class RobotPose:
    """Where the robot is, in the map frame of the grid.

    Attributes:
        x, z: metres (the grid's first and second axes).
        yaw: degrees, 0 facing +z and 90 facing +x (the benchmark's convention).
        horizon: camera tilt in degrees, positive looking down (snapped to 0 or 30).
    """

    x: float
    z: float
    yaw: float
    horizon: float = 0.0


@dataclass(frozen=True)
class Detection:
    """One detector report: a category at an estimated position (metres) with a confidence."""

    category: str
    x: float
    z: float
    confidence: float = 1.0


@dataclass(frozen=True)
class Landmark:
    """An object of a prior map: its category and axis-aligned box (centre and size, metres; y
    up from the floor)."""

    category: str
    x: float
    z: float
    y: float = 0.5
    size_x: float = 0.5
    size_y: float = 1.0
    size_z: float = 0.5


def _finite(value: Any, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: {value!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{what}: {value!r} is not a finite number")
    return v


@dataclass(frozen=True)
class _Form:
    """How a record may be given as a plain sequence, for :func:`_record` and its messages.

    Attributes:
        lengths: the accepted numbers of values.  fields: the values, as messages name them.
        short: the sequence in "expected a <record> or <short>" (default: ``fields``).
        say_count: whether a wrong length's message gives the number of values.
    """

    lengths: range
    fields: str
    short: str | None = None
    say_count: bool = False


_FORMS: dict[type, _Form] = {
    RobotPose: _Form(range(3, 5), "(x, z, yaw[, horizon])", say_count=True),
    Detection: _Form(range(3, 5), "(category, x, z[, confidence])", "(category, x, z, confidence)"),
    Landmark: _Form(
        range(3, 8), "(category, x, z[, y, size_x, size_y, size_z])", "(category, x, z, ...)"
    ),
}

R = TypeVar("R", RobotPose, Detection, Landmark)


def _record(value: Any, cls: type[R], what: str) -> R:
    """``value`` itself when it is a ``cls``, else ``cls(*value)`` from a sequence of the
    lengths of its :data:`_FORMS` entry; a record with a category must have a non-empty string.
    Messages name the input (``what``: ``pose``, ``detection 2``)."""
    if not isinstance(value, cls):
        form = _FORMS[cls]
        expected = f"{what} {value!r}: expected a {cls.__name__} or {form.short or form.fields}"
        if isinstance(value, (str, bytes)):
            raise ValueError(expected)
        try:
            values = list(value)
        except TypeError:
            raise ValueError(expected) from None
        if len(values) not in form.lengths:
            got = f", got {len(values)} values" if form.say_count else ""
            raise ValueError(f"{what} {value!r}: expected {form.fields}{got}")
        value = cls(*values)
    if isinstance(value, Detection | Landmark) and not (
        isinstance(value.category, str) and value.category
    ):
        raise ValueError(f"{what}: category {value.category!r} is not a non-empty string")
    return value


def as_pose(pose: RobotPose | Sequence[float]) -> RobotPose:
    """A checked :class:`RobotPose` from a record or an (x, z, yaw[, horizon]) sequence."""
    pose = _record(pose, RobotPose, "pose")
    return RobotPose(
        *(_finite(getattr(pose, k), f"pose.{k} of {pose}") for k in ("x", "z", "yaw", "horizon"))
    )


def as_detection(d: Detection | Sequence[Any], i: int) -> Detection:
    """A checked :class:`Detection` (``i``: its index in the update, for the message)."""
    d = _record(d, Detection, f"detection {i}")
    conf = _finite(d.confidence, f"detection {i} ({d.category}) confidence")
    if not 0.0 <= conf <= 1.0:
        raise ValueError(f"detection {i} ({d.category}): confidence {conf} outside [0, 1]")
    return Detection(
        d.category,
        _finite(d.x, f"detection {i} ({d.category}) x"),
        _finite(d.z, f"detection {i} ({d.category}) z"),
        conf,
    )


def as_landmark(m: Landmark | Sequence[Any], i: int) -> Landmark:
    """A checked :class:`Landmark` from a record or (category, x, z[, y, sx, sy, sz])."""
    m = _record(m, Landmark, f"landmark {i}")
    nums = [
        _finite(getattr(m, k), f"landmark {i} ({m.category}) {k}")
        for k in ("x", "z", "y", "size_x", "size_y", "size_z")
    ]
    if min(nums[3:]) <= 0:
        raise ValueError(f"landmark {i} ({m.category}): sizes must be > 0, got {nums[3:]}")
    return Landmark(m.category, *nums)


class CategoryResolver:
    """Maps category names onto the policy's vocabulary.

    A known name is itself. An unknown one is, with ``unknown="map"``, the known category whose
    text embedding (the checkpoint's sentence-transformers model) is nearest by cosine, logged
    once; with ``unknown="refuse"`` a ``ValueError``, also logged.

    Args:
        vocab: the policy's categories.
        embeddings: (V, D) their unit-norm text embeddings.
        encoder: embeds unknown names (a ``loat_graph.affinity.TextEncoder``).
        unknown: ``map`` or ``refuse``.
    """

    def __init__(
        self, vocab: tuple[str, ...], embeddings: np.ndarray, encoder: Any, unknown: str = "map"
    ) -> None:
        if unknown not in UNKNOWN_POLICIES:
            raise ValueError(f"unknown_categories={unknown!r}: expected one of {UNKNOWN_POLICIES}")
        self.vocab, self.unknown = vocab, unknown
        self.index = {c: i for i, c in enumerate(vocab)}
        self.embeddings = np.asarray(embeddings, dtype=np.float32)
        self.encoder = encoder
        self._mapped: dict[str, str] = {}

    def resolve(self, name: str, what: str) -> int:
        """Vocabulary index of ``name`` (``what`` names the input in messages)."""
        i = self.index.get(name)
        if i is not None:
            return i
        if self.unknown == "refuse":
            log.warning("%s: unknown category %r refused (unknown_categories=refuse)", what, name)
            raise ValueError(
                f"{what}: unknown category {name!r} (not among the checkpoint's "
                f"{len(self.vocab)} categories; unknown_categories=refuse)"
            )
        if name not in self._mapped:
            e = np.asarray(self.encoder.embed([name]), dtype=np.float32)[0]
            sims = self.embeddings @ (e / max(float(np.linalg.norm(e)), 1e-12))
            self._mapped[name] = self.vocab[int(np.argmax(sims))]
            log.warning(
                "%s: unknown category %r mapped to %r (cosine %.2f)",
                what,
                name,
                self._mapped[name],
                float(np.max(sims)),
            )
        return self.index[self._mapped[name]]
