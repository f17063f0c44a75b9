"""The look-alike table: its embedding part is derived again from the shipped text-embedding
cache (mutual nearest neighbours above the threshold), and it is symmetric over the vocabulary."""

import numpy as np

from loat_graph.affinity import CachedEncoder
from loat_graph.scenes import vocabulary
from loat_graph.sim.detector import (
    EMBEDDING_PAIRS,
    EMBEDDING_THRESHOLD,
    HAND_PAIRS,
    NOT_LOOK_ALIKES,
    look_alike_matrix,
    look_alike_pairs,
)


def test_embedding_pairs_are_the_mutual_nearest_neighbours_of_the_shipped_cache():
    vocab = list(vocabulary())
    emb = CachedEncoder("all-MiniLM-L6-v2", allow_model=False).embed(vocab)  # the cache only
    sim = emb @ emb.T
    np.fill_diagonal(sim, -1.0)
    nn = sim.argmax(1)
    derived = {
        tuple(sorted((vocab[i], vocab[nn[i]])))
        for i in range(len(vocab))
        if nn[nn[i]] == i and sim[i, nn[i]] >= EMBEDDING_THRESHOLD
    }
    assert derived == {tuple(sorted(p)) for p in EMBEDDING_PAIRS}
    assert set(NOT_LOOK_ALIKES) <= set(EMBEDDING_PAIRS)


def test_table_holds_the_brief_pairs_and_is_symmetric():
    vocab = vocabulary()
    m = look_alike_matrix(vocab)
    assert (m == m.T).all() and not m.diagonal().any()
    for a, b in (
        ("ButterKnife", "Knife"),
        ("Cup", "Mug"),
        ("Pen", "Pencil"),
        ("Pillow", "TeddyBear"),
    ):
        assert m[vocab.index(a), vocab.index(b)]
    for a, b in NOT_LOOK_ALIKES:
        assert not m[vocab.index(a), vocab.index(b)]
    pairs = look_alike_pairs()
    assert set(HAND_PAIRS) <= set(pairs) and len(set(pairs)) == len(pairs)
    assert all(a in vocab and b in vocab for a, b in pairs)
