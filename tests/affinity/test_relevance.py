"""The shipped relevance table, its format checks, and the fallbacks."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence

import numpy as np
import pytest

from loat_graph.affinity.relevance import (
    EmbeddingFallback,
    RelevanceSource,
    RelevanceTable,
    TableWithFallback,
    relevance_matrix,
)
from loat_graph.scenes import vocabulary
from loat_graph.suites import load_suite


@pytest.fixture(scope="module")
def table() -> RelevanceTable:
    return RelevanceTable.load()


def test_shipped_table_covers_both_suites_and_vocabulary(table):
    vocab = vocabulary()
    assert set(table.objects) == set(vocab)
    targets = set(load_suite("hoz22").targets) | set(load_suite("small").targets)
    assert targets <= set(table.rows)
    assert set(table.rows) == set(vocab)
    for t in table.rows:
        assert all(table.covers(t, o) for o in vocab)
        assert table.value(t, t) == 1
    assert table.provenance["date"] == "2026-12-13"
    assert "Claude" in table.provenance["produced_by"]
    assert "{target_words}" in table.provenance["user_prompt"]


def test_table_values(table):
    s = table.relevance("Apple", ["Fridge", "Toilet", "Apple", "CounterTop"])
    assert s.dtype == np.float32 and s.tolist() == [1.0, 0.0, 1.0, 1.0]
    assert isinstance(table, RelevanceSource)


def small_doc(**over):
    doc = {
        "format": "loat_graph.relevance",
        "version": 1,
        "provenance": {},
        "objects": ["Apple", "Fridge", "Toilet"],
        "targets": {"Apple": {"relevant": ["Fridge"], "missing": ["Toilet"]}},
    }
    doc.update(over)
    return doc


def test_missing_pairs_and_unknown_target():
    t = RelevanceTable.from_dict(small_doc())
    assert t.value("Apple", "Fridge") == 1 and t.value("Apple", "Toilet") is None
    assert t.value("Apple", "Sink") is None and t.value("Fridge", "Apple") is None
    with pytest.raises(KeyError, match=r"does not cover target 'Apple' against \['Toilet'\]"):
        t.relevance("Apple", ["Fridge", "Toilet"])
    with pytest.raises(KeyError, match="no row for target 'Fridge'"):
        t.relevance("Fridge", ["Apple"])
    with pytest.raises(ValueError, match="did you mean Apple"):
        t.relevance("Appel", ["Fridge"])


@pytest.mark.parametrize(
    "over, match",
    [
        ({"version": 2}, "version 2, this package reads version 1"),
        ({"format": "other"}, "not a relevance table"),
        ({"objects": "Apple"}, "'objects' must be a list"),
        ({"targets": {"Apple": {"relevant": ["Sink"]}}}, r"targets/Apple: \['Sink'\] are not in"),
        ({"targets": {"Apple": {"relevant": ["Fridge"], "missing": ["Fridge"]}}}, "both relevant"),
        ({"targets": {"Apple": ["Fridge"]}}, "needs a 'relevant' list"),
    ],
)
def test_bad_tables(tmp_path, over, match):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(small_doc(**over)))
    with pytest.raises(ValueError, match=match) as info:
        RelevanceTable.load(path)
    assert str(path) in str(info.value)


def test_with_row_and_atomic_save(tmp_path):
    t = RelevanceTable.from_dict(small_doc())
    t2 = t.with_row("Apple", {"Toilet"}, ["Toilet"], "m", "2026-12-13")
    assert t2.value("Apple", "Toilet") == 1 and t2.value("Apple", "Fridge") == 1
    t3 = t2.with_row("Toilet", set(), ["Apple", "Sink"], "m", "d")
    assert t3.objects == ("Apple", "Fridge", "Toilet", "Sink")
    assert t3.value("Toilet", "Apple") == 0 and t3.value("Toilet", "Fridge") is None
    assert t3.value("Apple", "Sink") is None  # a new column is missing in the old rows
    path = t3.save(tmp_path / "x.json")
    back = RelevanceTable.load(path)
    assert back.to_dict() == t3.to_dict()
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # no temporary left behind


class FakeEncoder:
    model_name, dim = "fake", 2
    VEC = {"Apple": [1.0, 0.0], "Tomato": [0.8, 0.6], "Toilet": [0.0, 1.0], "Fridge": [0.6, 0.8]}

    def embed(self, names: Sequence[str]) -> np.ndarray:
        return np.asarray([self.VEC[n] for n in names], np.float32)


def test_embedding_fallback_exact():
    fb = EmbeddingFallback(FakeEncoder(), threshold=0.7)
    assert np.allclose(fb.similarity("Apple", ["Tomato", "Toilet", "Fridge"]), [0.8, 0.0, 0.6])
    assert fb.relevance("Apple", ["Tomato", "Toilet", "Fridge", "Apple"]).tolist() == [1, 0, 0, 1]
    with pytest.raises(ValueError, match="threshold"):
        EmbeddingFallback(FakeEncoder(), threshold=2.0)


def test_table_with_fallback_warns_once_per_pair(caplog):
    t = RelevanceTable.from_dict(small_doc())
    src = TableWithFallback(
        t, EmbeddingFallback(FakeEncoder(), 0.5), known=["Apple", "Fridge", "Toilet", "Tomato"]
    )
    with caplog.at_level(logging.WARNING, logger="loat_graph.affinity.relevance"):
        a = src.relevance("Apple", ["Fridge", "Toilet", "Tomato"])
        b = src.relevance("Apple", ["Toilet", "Tomato"])
    assert a.tolist() == [1.0, 0.0, 1.0] and b.tolist() == [0.0, 1.0]
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == 2
    assert "object Toilet" in warned[0] and "object Tomato" in warned[1]
    with pytest.raises(ValueError, match="unknown object category 'Tomatoe'"):
        src.relevance("Apple", ["Tomatoe"])
    m = relevance_matrix(src, ["Apple", "Tomato"], ["Fridge", "Tomato"])
    assert m.tolist() == [[1.0, 1.0], [1.0, 1.0]]  # Tomato row from the fallback (cos 0.96 Fridge)
