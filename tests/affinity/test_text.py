"""Category words, the committed embedding cache and (slow) the real offline model."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from loat_graph.affinity.text import (
    CachedEncoder,
    SentenceTransformerEncoder,
    TextEncoder,
    build_embedding_cache,
    category_to_words,
    vocabulary_hash,
)
from loat_graph.scenes import vocabulary


@pytest.mark.parametrize(
    "name, words",
    [
        ("CoffeeMachine", "coffee machine"),
        ("HandTowelHolder", "hand towel holder"),
        ("TVStand", "tv stand"),
        ("CD", "cd"),
        ("Apple", "apple"),
        ("ArmChair", "armchair"),
        ("BasketBall", "basketball"),
        ("Desktop", "desktop computer"),
        ("wine glass", "wine glass"),
    ],
)
def test_category_to_words(name, words):
    assert category_to_words(name) == words


def test_committed_cache_covers_vocabulary():
    enc = CachedEncoder(allow_model=False)
    assert isinstance(enc, TextEncoder)
    vocab = vocabulary()
    assert len(vocab) == 117
    assert set(enc.names) == set(vocab)
    assert enc.vocab_hash == vocabulary_hash(vocab)
    assert enc.model_name == "all-MiniLM-L6-v2" and enc.dim == 384
    e = enc.embed(["Apple", "Toilet", "Apple"])
    assert e.shape == (3, 384) and e.dtype == np.float32
    assert np.allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    assert np.array_equal(e[0], e[2])
    with pytest.raises(KeyError, match="not in the embedding cache"):
        enc.embed(["Spaceship"])


class FakeEncoder:
    model_name = "fake"
    dim = 2

    def __init__(self) -> None:
        self.calls: list[list[str]] = []

    def embed(self, names: Sequence[str]) -> np.ndarray:
        self.calls.append(list(names))
        return np.asarray([[1.0, 0.0] if n < "M" else [0.0, 1.0] for n in names], np.float32)


def test_cache_roundtrip_and_on_demand_names(tmp_path):
    fake = FakeEncoder()
    path = build_embedding_cache(["Bed", "Apple"], path=tmp_path / "fake.npz", encoder=fake)
    with np.load(path, allow_pickle=False) as z:
        assert list(z["names"]) == ["Apple", "Bed"] and str(z["model"]) == "fake"
    other = FakeEncoder()
    enc = CachedEncoder("fake", path, fallback=other)
    out = enc.embed(["Bed", "Zebra", "Zebra"])
    assert np.array_equal(out, [[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    enc.embed(["Zebra"])
    assert other.calls == [["Zebra"]]  # embedded once, then kept
    with pytest.raises(ValueError, match="holds embeddings of model 'fake'"):
        CachedEncoder("all-MiniLM-L6-v2", path)
    with pytest.raises(FileNotFoundError, match="no embedding cache"):
        CachedEncoder("fake", tmp_path / "missing.npz")


@pytest.mark.slow
def test_real_model_offline_matches_cache(monkeypatch):
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    enc = SentenceTransformerEncoder()
    e = enc.embed(["CoffeeMachine", "Apple"])
    import os

    assert os.environ["HF_HUB_OFFLINE"] == "1"
    cached = CachedEncoder(allow_model=False).embed(["CoffeeMachine", "Apple"])
    assert e.shape == (2, 384)
    assert np.allclose(e, cached, atol=1e-5)
