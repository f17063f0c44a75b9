"""Clustering poses into zones: HOZ's k-means on presence vectors, and a position-aware k-means.

Both are deterministic for a seed and never return an empty cluster.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def hoz_distance(x: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """HOZ's clustering distance between presence vectors and zone centres.

    .. math:: d(x, c) = \\lVert x - c \\rVert_2 + \\frac{1}{x \\cdot c + 0.1}

    (Zhang et al. 2021, HOZ, ``graph_generation/my_cluster.py``): the second term pulls a pose
    towards centres that share its objects, so poses that see nothing in common are kept apart.

    Shapes: x (P, V), centers (K, V) -> (P, K).
    """
    x = np.asarray(x, dtype=np.float64)
    centers = np.asarray(centers, dtype=np.float64)
    dot = x @ centers.T  # (P, K)
    sq = (x * x).sum(1)[:, None] - 2.0 * dot + (centers * centers).sum(1)[None, :]
    return np.sqrt(np.maximum(sq, 0.0)) + 1.0 / (dot + 0.1)


def _fill_empty(labels: np.ndarray, dist: np.ndarray, k: int) -> np.ndarray:
    """Give every empty cluster the point of the largest cluster that lies farthest from that
    cluster's centre, so the largest cluster is split rather than an outlier isolated.

    Shapes: labels (N,), dist (N, K) point-to-centre distances -> (N,). Needs N >= K.
    """
    labels = labels.copy()
    own = dist[np.arange(len(labels)), labels]
    for c in range(k):
        counts = np.bincount(labels, minlength=k)
        if counts[c] > 0:
            continue
        donor = int(counts.argmax())
        members = np.flatnonzero(labels == donor)
        labels[members[np.argmax(own[members])]] = c
    return labels


def hoz_kmeans(
    x: np.ndarray,
    k: int,
    rng: np.random.Generator,
    max_iter: int = 300,
) -> tuple[np.ndarray, np.ndarray]:
    """HOZ's k-means: centres start uniform in [0, 1]^V, points go to the nearest centre by
    :func:`hoz_distance`, centres are the mean of their points, stop when nothing moves.

    One change from HOZ: HOZ re-seeds an empty cluster with a random vector, which can stay empty
    up to the iteration limit and then yields an empty zone; here an empty cluster takes the point
    of the largest cluster farthest from that cluster's centre, so every zone keeps a member.

    Shapes: x (P, V) presence vectors -> labels (P,) int64, centers (K, V) float64 (each centre is
    the frequency with which its points see each category).
    """
    x = np.asarray(x, dtype=np.float64)
    centers = rng.random((k, x.shape[1]))
    labels = np.full(len(x), -1, dtype=np.int64)
    for _ in range(max_iter):
        dist = hoz_distance(x, centers)
        new = _fill_empty(dist.argmin(1), dist, k)
        if np.array_equal(new, labels):
            break
        labels = new
        centers = np.stack([x[labels == c].mean(0) for c in range(k)])
    return labels, centers


def _sqdist(z: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances, (N, D) x (K, D) -> (N, K)."""
    return np.maximum((z * z).sum(1)[:, None] - 2.0 * z @ c.T + (c * c).sum(1)[None, :], 0.0)


def _lloyd(
    z: np.ndarray,
    k: int,
    rng: np.random.Generator,
    max_iter: int,
) -> tuple[np.ndarray, float]:
    """Euclidean k-means with k-means++ seeding; returns labels (N,) and inertia."""
    n = len(z)
    centers = [z[rng.integers(n)]]
    for _ in range(1, k):
        d2 = _sqdist(z, np.asarray(centers)).min(1)
        total = d2.sum()
        centers.append(z[rng.choice(n, p=d2 / total)] if total > 0 else z[rng.integers(n)])
    c = np.asarray(centers)
    labels = np.full(n, -1, dtype=np.int64)
    for _ in range(max_iter):
        dist = _sqdist(z, c)  # (N, K)
        new = _fill_empty(dist.argmin(1), dist, k)
        if np.array_equal(new, labels):
            break
        labels = new
        c = np.stack([z[labels == j].mean(0) for j in range(k)])
    inertia = float(((z - c[labels]) ** 2).sum())
    return labels, inertia


def position_kmeans(
    positions: np.ndarray,
    observations: np.ndarray,
    k: int,
    rng: np.random.Generator,
    obs_weight: float = 1.0,
    n_init: int = 4,
    max_iter: int = 100,
) -> np.ndarray:
    """Zones as places: k-means on cell position and what is seen from the cell.

    Each cell is embedded as :math:`z = [x, z, \\; w \\cdot \\bar o]` with the position in metres
    and :math:`\\bar o` the frequency with which the cell's poses record each category, so one
    unit of frequency difference weighs like ``obs_weight`` metres. Best of ``n_init`` k-means++
    runs (lowest inertia).

    Shapes: positions (N, 2) metres, observations (N, V) in [0, 1] -> labels (N,) int64.
    """
    z = np.hstack([np.asarray(positions, float), obs_weight * np.asarray(observations, float)])
    best, best_inertia = None, np.inf
    for _ in range(n_init):
        labels, inertia = _lloyd(z, k, rng, max_iter)
        if inertia < best_inertia - 1e-12:
            best, best_inertia = labels, inertia
    return best


def make_contiguous(
    cells: np.ndarray,
    labels: np.ndarray,
    k: int,
    max_pass: int = 20,
) -> np.ndarray:
    """Reassign cells cut off from their zone's largest 4-connected piece to the neighbouring
    zone they touch most, until every zone is one piece (or ``max_pass`` passes).

    Shapes: cells (N, 2) int grid coordinates, labels (N,) -> (N,) int64.
    """
    labels = np.asarray(labels, dtype=np.int64).copy()
    index = {tuple(c): i for i, c in enumerate(np.asarray(cells).tolist())}
    pairs = [
        (i, j)
        for i, (x, z) in enumerate(np.asarray(cells).tolist())
        for dx, dz in ((1, 0), (0, 1), (-1, 0), (0, -1))
        if (j := index.get((x + dx, z + dz))) is not None
    ]
    if not pairs:
        return labels
    src, dst = np.asarray(pairs).T
    n = len(labels)
    for _ in range(max_pass):
        same = labels[src] == labels[dst]
        adj = coo_matrix((np.ones(int(same.sum())), (src[same], dst[same])), shape=(n, n))
        _, comp = connected_components(adj, directed=False)
        stray = np.zeros(n, dtype=bool)
        for c in range(k):
            members = labels == c
            if not members.any():
                continue
            sizes = np.bincount(comp[members])
            stray |= members & (comp != sizes.argmax())
        if not stray.any():
            break
        votes = np.zeros((n, k))
        ok = stray[src] & (labels[src] != labels[dst]) & ~stray[dst]
        np.add.at(votes, (src[ok], labels[dst[ok]]), 1.0)
        movable = stray & (votes.sum(1) > 0)
        labels[movable] = votes[movable].argmax(1)
    return labels
