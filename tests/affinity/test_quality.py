"""Co-location, precision/recall and Prompter agreement on hand-made data."""

from __future__ import annotations

import numpy as np
import pytest

from loat_graph.affinity.quality import (
    aabb_gaps,
    colocated_types,
    load_prompter,
    precision_recall,
    prompter_agreement,
)
from tests.conftest import make_scene, obj


def test_aabb_gaps():
    c = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    s = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    assert np.allclose(aabb_gaps(c, s), [[0.0, 1.0], [1.0, 0.0]])
    assert np.allclose(aabb_gaps(c, s, point=True), [[0.0, 1.5], [1.5, 0.0]])


def test_colocated_types():
    counter = obj("CounterTop", 0.0, 0.0, size=1.0, id="Counter1")
    apple = obj("Apple", 5.0, 5.0, parents=("Counter1",))  # far, but on the counter
    mug = obj("Mug", 1.2, 0.0)  # centre 0.7 m from the counter's box
    bed = obj("Bed", 3.0, 0.0, size=0.2)  # 1.6 m from the mug's box
    scene = make_scene([(0, 0)], [counter, apple, mug, bed])
    got = colocated_types([scene], radius=1.0)
    assert got["Apple"] == {"CounterTop"}
    assert got["Mug"] == {"CounterTop"}
    assert got["CounterTop"] == set()  # the counter's centre is 1.1 m from the mug's box
    assert got["Bed"] == set()
    box = colocated_types([scene], radius=1.0, point=False)
    assert box["CounterTop"] == {"Mug"}  # box to box: 0.6 m


def test_precision_recall_exact():
    pred = {"A": {"B", "C"}, "B": {"A"}}
    truth = {"A": {"B"}, "B": {"C"}}
    pr = precision_recall(pred, truth, ["A", "B"], ["A", "B", "C"])
    assert (pr.precision, pr.recall, pr.n_pairs, pr.n_predicted, pr.n_true) == (
        pytest.approx(1 / 3),
        0.5,
        4,
        3,
        2,
    )
    assert pr.f1 == pytest.approx(0.4)


def test_prompter(tmp_path):
    path = tmp_path / "p.csv"
    rows = [",object,receps,scores"]
    scores = {"Sink": -1.0, "Desk": -2.0, "Bed": -3.0, "Sofa": -4.0, "Cart": 0.0, "Apple": 1.0}
    rows += [f"{i},Apple,{r},{v}" for i, (r, v) in enumerate(scores.items())]
    path.write_text("\n".join(rows) + "\n")
    pr = load_prompter(path)
    assert pr["Apple"]["Sink"] == -1.0
    known = ["Apple", "Sink", "Desk", "Bed", "Sofa"]  # Cart is not in the vocabulary
    ag = prompter_agreement({"Apple": {"Sink", "Sofa"}}, pr, known, k=2)
    # top-2 {Sink, Desk} vs {Sink, Sofa}: F1 = 2*1/(2+2); top-1 Sink hit;
    # AUC: positives (-1, -4) over negatives (-2, -3): 2 of 4 pairs
    assert (ag.f1_at_k, ag.top1_hit, ag.auc, ag.n_objects, ag.n_receptacles) == (
        0.5,
        1.0,
        0.5,
        1,
        4,
    )
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="expected columns"):
        load_prompter(bad)
