"""Shortest paths on the pose graph, by one multi-source search on the reversed graph."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from loat_graph.sim.grid import Action

UNREACHABLE = -1


def reversed_graph(next_pose: np.ndarray) -> csr_matrix:
    """CSR matrix with an edge q -> p for every non-Done action taking p to q (p != q)."""
    n = next_pose.shape[0]
    src = np.repeat(np.arange(n), Action.DONE)
    dst = next_pose[:, : Action.DONE].reshape(-1)
    keep = src != dst
    return csr_matrix((np.ones(int(keep.sum())), (dst[keep], src[keep])), shape=(n, n))


def distance_to_goals(
    next_pose: np.ndarray,
    goal: np.ndarray,
    count_done: bool = True,
    reverse: csr_matrix | None = None,
) -> np.ndarray:
    """Fewest actions from every pose to the nearest goal pose.

    With ``count_done`` the final Done counts, as in SAVN's ``compute_spl``: a goal pose is at
    distance 1. Poses that cannot reach a goal get ``UNREACHABLE`` (-1).

    Args:
        next_pose: (P, 6) transition table.
        goal: (P,) bool goal poses.
        reverse: the reversed graph, when the caller has it already (saves its construction).
    Returns:
        (P,) int32.
    """
    goal = np.asarray(goal, dtype=bool)
    n = next_pose.shape[0]
    if goal.shape != (n,):
        raise ValueError(f"goal mask has shape {goal.shape}, expected ({n},)")
    out = np.full(n, UNREACHABLE, dtype=np.int32)
    sources = np.flatnonzero(goal)
    if len(sources) == 0:
        return out
    rev = reversed_graph(next_pose) if reverse is None else reverse
    dist = dijkstra(rev, directed=True, indices=sources, unweighted=True, min_only=True)
    ok = np.isfinite(dist)
    out[ok] = dist[ok].astype(np.int32) + (1 if count_done else 0)
    return out


def distances_to_poses(
    next_pose: np.ndarray, poses: np.ndarray, reverse: csr_matrix | None = None
) -> np.ndarray:
    """(G, P) int32 fewest actions (no Done) from every pose to each of ``poses`` (G,) pose ids,
    one search per pose; ``UNREACHABLE`` (-1) where a pose cannot reach it."""
    poses = np.asarray(poses, np.int64)
    n = next_pose.shape[0]
    out = np.full((len(poses), n), UNREACHABLE, dtype=np.int32)
    if len(poses) == 0:
        return out
    rev = reversed_graph(next_pose) if reverse is None else reverse
    dist = np.atleast_2d(dijkstra(rev, directed=True, indices=poses, unweighted=True))
    ok = np.isfinite(dist)
    out[ok] = dist[ok].astype(np.int32)
    return out
