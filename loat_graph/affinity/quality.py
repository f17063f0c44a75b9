"""Measures of a relevance source against real evidence: co-location in scenes and agreement with
Prompter's GPT receptacle scores (used by scripts/relevance_report.py)."""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from loat_graph.affinity.relevance import RelevanceSource
from loat_graph.scenes import Scene


def aabb_gaps(centers: np.ndarray, sizes: np.ndarray, point: bool = False) -> np.ndarray:
    r"""Pairwise Euclidean gaps between axis-aligned boxes (0 where they touch or overlap):
    :math:`g_{ab} = \lVert \max(0, |c_a - c_b| - (s_a + s_b) / 2) \rVert_2`; with ``point``,
    from the centre of box a to box b: :math:`\lVert \max(0, |c_a - c_b| - s_b / 2) \rVert_2`.

    Shapes:
        - **centers**, **sizes**: :math:`(N, 3)`.
        - **output**: :math:`(N, N)`, row a, column b.
    """
    half_a = 0.0 if point else sizes[:, None, :] / 2
    d = np.abs(centers[:, None, :] - centers[None, :, :]) - half_a - sizes[None, :, :] / 2
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1)


def colocated_types(
    scenes: Iterable[Scene], radius: float = 1.0, point: bool = True
) -> dict[str, set[str]]:
    """For each object type t, the types o != t co-located with it in some scene: an instance
    of t has an o as parent receptacle, or lies within ``radius`` metres of an o. "Lies within"
    is measured from the instance's box centre to the o's bounding box (``point=True``) or
    between the two boxes (``point=False``, more generous)."""
    out: dict[str, set[str]] = defaultdict(set)
    for scene in scenes:
        objs = scene.objects
        if not objs:
            continue
        type_of = {o.id: o.type for o in objs}
        gaps = aabb_gaps(
            np.asarray([o.aabb_center for o in objs], dtype=float),
            np.asarray([o.aabb_size for o in objs], dtype=float),
            point=point,
        )
        for i, o in enumerate(objs):
            near = {objs[j].type for j in np.flatnonzero(gaps[i] <= radius)}
            near |= {type_of[p] for p in o.parents if p in type_of}
            out[o.type] |= near - {o.type}
    return dict(out)


@dataclass(frozen=True)
class PrecisionRecall:
    """Micro-averaged over (target, object) pairs."""

    precision: float
    recall: float
    f1: float
    n_pairs: int
    n_predicted: int
    n_true: int


def precision_recall(
    predicted: Mapping[str, set[str]],
    truth: Mapping[str, set[str]],
    targets: Sequence[str],
    objects: Sequence[str],
) -> PrecisionRecall:
    """Precision and recall of predicted relevant pairs against true pairs, over all pairs
    (t, o) with t in ``targets``, o in ``objects`` and o != t. Empty denominators give 0."""
    tp = n_pred = n_true = n = 0
    objs = set(objects)
    for t in targets:
        cand = objs - {t}
        p, g = predicted.get(t, set()) & cand, truth.get(t, set()) & cand
        tp += len(p & g)
        n_pred += len(p)
        n_true += len(g)
        n += len(cand)
    prec = tp / n_pred if n_pred else 0.0
    rec = tp / n_true if n_true else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return PrecisionRecall(prec, rec, f1, n, n_pred, n_true)


def relevant_sets(
    source: RelevanceSource, targets: Sequence[str], objects: Sequence[str]
) -> dict[str, set[str]]:
    """For each target, the objects (other than itself) the source marks relevant."""
    out = {}
    for t in targets:
        s = source.relevance(t, objects)
        out[t] = {o for o, v in zip(objects, s, strict=True) if v > 0 and o != t}
    return out


def load_prompter(path: str | Path) -> dict[str, dict[str, float]]:
    """Prompter's ``mlmscore_gpt.csv``: object -> receptacle -> GPT log-likelihood score."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no Prompter score file")
    out: dict[str, dict[str, float]] = defaultdict(dict)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = {"object", "receps", "scores"}
        if not need <= set(reader.fieldnames or ()):
            raise ValueError(f"{path}: expected columns {sorted(need)}, got {reader.fieldnames}")
        for row in reader:
            out[row["object"]][row["receps"]] = float(row["scores"])
    return dict(out)


@dataclass(frozen=True)
class PrompterAgreement:
    """Agreement with Prompter's top receptacles, averaged over the objects both cover."""

    f1_at_k: float  # mean F1 between Prompter's top-k receptacles and the source's relevant ones
    top1_hit: float  # share of objects whose Prompter top-1 receptacle the source marks relevant
    auc: float  # mean ROC AUC of Prompter's scores against the source's labels
    k: int
    n_objects: int
    n_receptacles: int


def _auc(scores: np.ndarray, labels: np.ndarray) -> float | None:
    pos, neg = scores[labels], scores[~labels]
    if len(pos) == 0 or len(neg) == 0:
        return None
    greater = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(greater / (len(pos) * len(neg)))


def prompter_agreement(
    predicted: Mapping[str, set[str]],
    prompter: Mapping[str, Mapping[str, float]],
    known: Sequence[str],
    k: int = 3,
) -> PrompterAgreement:
    """Compare, for each object o in both ``predicted`` and ``prompter``, Prompter's k
    best-scored receptacles (among those in ``known``, o itself excluded) with the receptacles
    the source marks relevant to o."""
    kn = set(known)
    f1s, hits, aucs, receps = [], [], [], set()
    for o in sorted(set(predicted) & set(prompter)):
        scores = {r: v for r, v in prompter[o].items() if r in kn and r != o}
        if len(scores) <= k:
            continue
        receps |= set(scores)
        ranked = sorted(scores, key=lambda r: (-scores[r], r))
        top, rel = set(ranked[:k]), predicted[o] & set(scores)
        tp = len(top & rel)
        f1s.append(2 * tp / (len(top) + len(rel)) if rel else 0.0)
        hits.append(float(ranked[0] in rel))
        names = list(scores)
        a = _auc(np.asarray([scores[r] for r in names]), np.asarray([r in rel for r in names]))
        if a is not None:
            aucs.append(a)
    return PrompterAgreement(_mean(f1s), _mean(hits), _mean(aucs), k, len(f1s), len(receps))


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else 0.0
