r"""Relevance sources :math:`S(o, t) \in \{0, 1\}` for the generalized affinities (LOAT eq. 3):
the versioned LLM table shipped in ``data/relevance/``, an embedding-similarity fallback and the
combination of both that the policy uses."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from loat_graph.affinity.text import TextEncoder
from loat_graph.io import atomic_write_json, read_json
from loat_graph.paths import data_dir
from loat_graph.scenes import check_category

log = logging.getLogger(__name__)

TABLE_FORMAT = "loat_graph.relevance"
TABLE_VERSION = 1
DEFAULT_TABLE = "ithor-relevance-v1.json"


@runtime_checkable
class RelevanceSource(Protocol):
    """Binary relevance of object types to a target category (the plug point of eq. 3)."""

    def relevance(self, target: str, objects: Sequence[str]) -> np.ndarray:
        """:math:`S(o_i, t)` for each ``objects[i]``: shape (N,), float32 in {0, 1}, and 1
        wherever ``objects[i] == target``."""
        ...


def relevance_matrix(
    source: RelevanceSource, targets: Sequence[str], objects: Sequence[str]
) -> np.ndarray:
    """:math:`S` of every target against every object type, shape (T, N), float32 (a lookup
    table the policy can index by target id once per episode)."""
    out = np.zeros((len(targets), len(objects)), dtype=np.float32)
    for i, t in enumerate(targets):
        out[i] = source.relevance(t, objects)
    return out


@dataclass(frozen=True)
class TableRow:
    """One target's answer: the relevant types, the types not asked yet, and who answered."""

    relevant: frozenset[str]
    missing: frozenset[str] = frozenset()
    answered_by: str = ""
    date: str = ""


def default_table_path() -> Path:
    return data_dir() / "relevance" / DEFAULT_TABLE


@dataclass(frozen=True, eq=False)
class RelevanceTable:
    r"""The LLM relevance table: for each target row, which object types (columns) are relevant.

    A pair (target, object) is *covered* when the target has a row and the object is a column
    not listed in the row's ``missing``. :math:`S(t, t) = 1` for every row. The file format is
    JSON with keys ``format`` (``"loat_graph.relevance"``), ``version`` (1), ``provenance``
    (prompt, producer, date, method), ``objects`` (the columns) and ``targets``
    (name -> ``{"relevant": [...], "missing": [...], "answered_by": str, "date": str}``);
    see docs/relevance.md.

    Args:
        objects (tuple of str): the column types.
        rows (Mapping[str, TableRow]): one row per target.
        provenance (dict): how the table was produced.
        path (Path, optional): the file it was read from, for error messages.
    """

    objects: tuple[str, ...]
    rows: Mapping[str, TableRow]
    provenance: Mapping[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def targets(self) -> tuple[str, ...]:
        return tuple(self.rows)

    def _where(self) -> str:
        return f"relevance table {self.path}" if self.path else "relevance table"

    def value(self, target: str, obj: str) -> int | None:
        """:math:`S(obj, target)`, or ``None`` when the table does not cover the pair."""
        row = self.rows.get(target)
        if row is None:
            return None
        if obj == target:
            return 1
        if obj in row.relevant:
            return 1
        if obj in row.missing or obj not in self._columns:
            return None
        return 0

    def covers(self, target: str, obj: str) -> bool:
        return self.value(target, obj) is not None

    @cached_property
    def _columns(self) -> frozenset[str]:
        return frozenset(self.objects)

    def relevance(self, target: str, objects: Sequence[str]) -> np.ndarray:
        """Strict lookup: raises ``KeyError`` naming the uncovered pairs (use
        :class:`TableWithFallback` to fall back on them instead)."""
        vals = [self.value(target, o) for o in objects]
        missing = [o for o, v in zip(objects, vals, strict=True) if v is None]
        if missing:
            if target not in self.rows:
                known = sorted(set(self.rows) | set(self.objects))
                check_category(target, known)  # raises with the closest names for a typo
                raise KeyError(
                    f"{self._where()} has no row for target {target!r}; extend it with "
                    "scripts/query_relevance.py --targets " + target
                )
            raise KeyError(
                f"{self._where()} does not cover target {target!r} against {missing}; "
                "extend it with scripts/query_relevance.py"
            )
        return np.asarray(vals, dtype=np.float32)

    def with_row(
        self,
        target: str,
        relevant: frozenset[str] | set[str],
        asked: Sequence[str],
        answered_by: str,
        date: str,
    ) -> RelevanceTable:
        """A new table where ``target``'s answers over ``asked`` are set (other answers kept).

        Types in ``asked`` that are not columns yet become columns, missing in the other rows.
        """
        new_cols = [o for o in dict.fromkeys(asked) if o not in self._columns]
        objects = self.objects + tuple(new_cols)
        rows = {
            t: TableRow(r.relevant, r.missing | set(new_cols), r.answered_by, r.date)
            for t, r in self.rows.items()
        }
        old = rows.get(target)
        asked_set = set(asked)
        if old is None:
            keep, missing = frozenset(), frozenset(o for o in objects if o not in asked_set)
        else:
            keep, missing = old.relevant - asked_set, old.missing - asked_set
        by = (
            answered_by
            if old is None or old.answered_by in ("", answered_by)
            else (f"{old.answered_by}; {answered_by}")
        )
        rows[target] = TableRow(
            frozenset(keep | (set(relevant) - {target})), frozenset(missing - {target}), by, date
        )
        return RelevanceTable(objects, rows, dict(self.provenance), self.path)

    def to_dict(self) -> dict[str, Any]:
        targets: dict[str, Any] = {}
        for t, r in self.rows.items():
            entry: dict[str, Any] = {"relevant": sorted(r.relevant)}
            if r.missing:
                entry["missing"] = sorted(r.missing)
            entry["answered_by"], entry["date"] = r.answered_by, r.date
            targets[t] = entry
        return {
            "format": TABLE_FORMAT,
            "version": TABLE_VERSION,
            "provenance": dict(self.provenance),
            "objects": list(self.objects),
            "targets": targets,
        }

    def save(self, path: str | Path | None = None) -> Path:
        """Write the table atomically (a reader or a crash never sees half a table)."""
        return atomic_write_json(path or self.path or default_table_path(), self.to_dict())

    @classmethod
    def from_dict(
        cls, doc: Any, where: str = "relevance table", path: Path | None = None
    ) -> RelevanceTable:
        if not isinstance(doc, dict) or doc.get("format") != TABLE_FORMAT:
            got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise ValueError(
                f"{where}: not a relevance table (format {got!r}, expected {TABLE_FORMAT!r})"
            )
        if doc.get("version") != TABLE_VERSION:
            raise ValueError(
                f"{where}: relevance table version {doc.get('version')!r}, this "
                f"package reads version {TABLE_VERSION}; regenerate it with "
                "scripts/make_relevance_table.py or scripts/query_relevance.py"
            )
        objects, targets = doc.get("objects"), doc.get("targets")
        if not isinstance(objects, list) or not all(isinstance(o, str) for o in objects):
            raise ValueError(f"{where}: key 'objects' must be a list of category names")
        if not isinstance(targets, dict):
            raise ValueError(f"{where}: key 'targets' must map target names to rows")
        cols, rows = set(objects), {}
        for t, r in targets.items():
            if not isinstance(r, dict) or not isinstance(r.get("relevant"), list):
                raise ValueError(f"{where}: targets/{t}: a row needs a 'relevant' list")
            rel, miss = set(r["relevant"]), set(r.get("missing", ()))
            bad = sorted((rel | miss) - cols)
            if bad:
                raise ValueError(f"{where}: targets/{t}: {bad} are not in 'objects'")
            if rel & miss:
                raise ValueError(
                    f"{where}: targets/{t}: {sorted(rel & miss)} are both relevant and missing"
                )
            rows[t] = TableRow(
                frozenset(rel),
                frozenset(miss),
                str(r.get("answered_by", "")),
                str(r.get("date", "")),
            )
        return cls(tuple(objects), rows, dict(doc.get("provenance") or {}), path)

    @classmethod
    def load(cls, path: str | Path | None = None) -> RelevanceTable:
        """Read and validate a table (default: the shipped ``data/relevance/`` table)."""
        path = Path(path or default_table_path())
        return cls.from_dict(read_json(path), str(path), path)


def load_relevance_table(path: str | Path | None = None) -> RelevanceTable:
    """:meth:`RelevanceTable.load` as a function (a ``_target_`` for configs)."""
    return RelevanceTable.load(path)


class EmbeddingFallback:
    r"""Relevance from text-embedding similarity: :math:`S(o, t) = [\cos(e(o), e(t)) \ge \tau]`,
    and :math:`S(t, t) = 1`.

    Args:
        encoder (TextEncoder): embeds the category names.
        threshold (float): :math:`\tau`. (default: ``0.5``, chosen before any measurement)
    """

    def __init__(self, encoder: TextEncoder, threshold: float = 0.5) -> None:
        if not -1.0 <= threshold <= 1.0:
            raise ValueError(f"EmbeddingFallback: threshold {threshold} outside [-1, 1]")
        self.encoder = encoder
        self.threshold = threshold

    def similarity(self, target: str, objects: Sequence[str]) -> np.ndarray:
        """Cosine similarities, shape (N,), float32."""
        emb = self.encoder.embed([target, *objects])
        emb = emb / np.maximum(np.linalg.norm(emb, axis=1, keepdims=True), 1e-12)
        return (emb[1:] @ emb[0]).astype(np.float32)

    def relevance(self, target: str, objects: Sequence[str]) -> np.ndarray:
        out = (self.similarity(target, objects) >= self.threshold).astype(np.float32)
        out[[i for i, o in enumerate(objects) if o == target]] = 1.0
        return out


class TableWithFallback:
    r"""The table where it covers a pair, the fallback elsewhere, with one warning per pair.

    Category names are checked against ``known`` first, so a typo raises (with the closest
    names) instead of silently falling back.

    Args:
        table (RelevanceTable): the LLM table.
        fallback (RelevanceSource): used for pairs the table does not cover.
        known (sequence of str, optional): the valid category names.
            (default: the table's targets and columns)
    """

    def __init__(
        self, table: RelevanceTable, fallback: RelevanceSource, known: Sequence[str] | None = None
    ) -> None:
        self.table = table
        self.fallback = fallback
        self.known = tuple(
            sorted(set(known) if known is not None else set(table.targets) | set(table.objects))
        )
        self._warned: set[tuple[str, str]] = set()

    def relevance(self, target: str, objects: Sequence[str]) -> np.ndarray:
        for name in (target, *objects):
            check_category(name, self.known)
        vals = [self.table.value(target, o) for o in objects]
        gaps = [i for i, v in enumerate(vals) if v is None]
        out = np.asarray([0 if v is None else v for v in vals], dtype=np.float32)
        if gaps:
            fb = self.fallback.relevance(target, [objects[i] for i in gaps])
            for k, i in enumerate(gaps):
                out[i] = fb[k]
                pair = (target, objects[i])
                if pair not in self._warned:
                    self._warned.add(pair)
                    log.warning(
                        "relevance: %s does not cover (target %s, object %s); using the "
                        "fallback (%s), S = %d",
                        self.table._where(),
                        target,
                        objects[i],
                        type(self.fallback).__name__,
                        int(fb[k]),
                    )
        return out
