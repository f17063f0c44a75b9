"""Training-free zone-level baselines for ``loat-eval agent=<name>``: random, nearest unvisited,
LLM-greedy (ESC / L3MVN style) and an oracle that knows where the target is.

All of them act in the zone-level environment of the trained policies (same zone graphs, same
anchor walks and local searches, same low-level step accounting), so their SR/SPL compare
directly with a checkpoint's. Once every zone has been visited they fall back on local searches
(:func:`search_fallback`), which reach targets that no anchor walk sees.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from loat_graph.affinity import (
    CachedEncoder,
    EmbeddingFallback,
    TableWithFallback,
    generalized_affinity,
    load_relevance_table,
    relevance_matrix,
)
from loat_graph.baselines.lookahead import ZoneState, simulate_decision, valid_zones
from loat_graph.graph import ZoneSettings
from loat_graph.policy.agent import ZoneAgent
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneObs
from loat_graph.scenes import vocabulary


def searchable(zenv: ZoneNavEnv) -> np.ndarray:
    """(K,) bool zones with a cell not reached yet in the episode (a local search finds news)."""
    return ~zenv.rules.exhausted(zenv.visited_cells)


def search_cost(obs: ZoneObs) -> np.ndarray:
    """(K,) actions / 100 before a local search of each zone can start: 0 for the zone the agent
    stands at the anchor of or is inside after visiting it, else the walk to the anchor."""
    cost = obs.anchor_dist.copy()
    if obs.visited[obs.agent_zone]:
        cost[obs.agent_zone] = 0.0
    return cost


def _first(candidates: np.ndarray, keys: Sequence[np.ndarray]) -> int:
    """The candidate zone that sorts first by ``keys`` (most significant first), then by id."""
    idx = np.flatnonzero(candidates)
    order = np.lexsort([idx, *(np.round(k[idx], 9) for k in reversed(keys))])
    return int(idx[order[0]])


def search_fallback(obs: ZoneObs, zenv: ZoneNavEnv, keys: Sequence[np.ndarray] = ()) -> int:
    """The zone to choose once every zone is visited: among valid zones that still have
    unreached cells, the first by ``keys`` then by :func:`search_cost` (choosing it searches it, or
    walks to its anchor first); when every cell has been reached, the nearest valid anchor."""
    cand = obs.valid & searchable(zenv)
    if not cand.any():
        return _first(obs.valid, [obs.anchor_dist])
    return _first(cand, [*keys, search_cost(obs)])


def default_graphs(settings: ZoneSettings | None, use_prior: bool) -> SceneGraphs:
    return SceneGraphs(settings or ZoneSettings(), use_prior=use_prior)


class RandomZoneAgent(ZoneAgent):
    """Uniform over the valid zones at every decision (seeded per episode).

    Args:
        settings: how zone graphs are built (default: ``ZoneSettings()``, as ``conf/train.yaml``).
        look_around: turn a full circle on arriving at an anchor (default off).
    """

    def __init__(self, settings: ZoneSettings | None = None, look_around: bool = False) -> None:
        super().__init__(default_graphs(settings, use_prior=False), look_around)

    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        return int(self.rng.choice(np.flatnonzero(obs.valid)))


class NearestUnvisitedAgent(ZoneAgent):
    """Frontier-style exploration: the valid zone with the nearest anchor (``anchor_dist``) among
    those not visited yet; when all are visited, :func:`search_fallback` by distance.

    Args:
        settings: how zone graphs are built (default: ``ZoneSettings()``).
        look_around: turn a full circle on arriving at an anchor (default off).
    """

    def __init__(self, settings: ZoneSettings | None = None, look_around: bool = False) -> None:
        super().__init__(default_graphs(settings, use_prior=False), look_around)

    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        fresh = obs.valid & ~obs.visited
        if fresh.any():
            return _first(fresh, [obs.anchor_dist])
        return search_fallback(obs, env)


def llm_relevance(
    vocab: Sequence[str] | None = None,
    table: str | None = None,
    text_model: str = "all-MiniLM-L6-v2",
    threshold: float = 0.5,
) -> np.ndarray:
    """(V, V) float32 binary relevance S[target, object] over ``vocab`` (default: the scene
    file's vocabulary): the shipped LLM table, with the embedding fallback for pairs it does not
    cover (the same source as ``loat_graph.policy.build.build_policy``)."""
    vocab = tuple(vocab or vocabulary())
    source = TableWithFallback(
        load_relevance_table(table),
        EmbeddingFallback(CachedEncoder(text_model), threshold),
        known=vocab,
    )
    return relevance_matrix(source, vocab, vocab)


SCORES = ("mean", "sum", "weighted")


def zone_relevance_scores(
    relevance: np.ndarray, features: np.ndarray, present: np.ndarray, score: str = "mean"
) -> tuple[np.ndarray, np.ndarray]:
    r"""Zone scores from generalized affinities (LOAT eq. 3) with no learning.

    With :math:`A_G` eq. 3 of :math:`S(\cdot, t)` over the present objects :math:`\mathcal{P}`
    and :math:`O_k = \{o \in \mathcal{P} : f_{k,o} > 0\}` the objects of zone :math:`k`:

    - ``mean``: :math:`s_k = |O_k|^{-1} \sum_{o \in O_k} A_{G,o}` (0 for an empty zone);
    - ``sum``: :math:`s_k = \sum_{o \in O_k} A_{G,o}`, the share of the relevant mass in the zone;
    - ``weighted``: :math:`s_k = \sum_{o \in \mathcal{P}} f_{k,o} A_{G,o}`, weighted by how often
      the zone's poses see each object.

    Shapes: relevance (V,) S of each object to the target, features (K, V), present (V,) bool
    -> (scores (K,), A_G (V,)).
    """
    if score not in SCORES:
        raise ValueError(f"zone_relevance_scores: score={score!r}; expected one of {SCORES}")
    a_g = generalized_affinity(
        torch.as_tensor(relevance, dtype=torch.float32), torch.as_tensor(present, dtype=torch.bool)
    ).numpy()  # (V,)
    member = (features > 0) & present[None, :]  # (K, V)
    if score == "weighted":
        return (features * present[None, :]) @ a_g, a_g
    total = (member * a_g).sum(1)  # (K,)
    return (total if score == "sum" else total / np.maximum(member.sum(1), 1)), a_g


class LLMGreedyAgent(ZoneAgent):
    r"""Greedy on generalized affinities, with no learning (ESC, Zhou et al. 2023; L3MVN, Yu et
    al. 2023): the unvisited valid zone with the highest score :func:`zone_relevance_scores`,
    ties broken by anchor distance; once all are visited, the local search of the best zone.

    With ``target_first`` (default), a zone whose online features record the target itself
    comes before any score (ESC heads straight for a detected goal): the mean of eq. 3 over a
    zone's objects would otherwise rank a Fridge's zone full of furniture below a zone holding
    one relevant object.

    Args:
        settings: how zone graphs are built (default: ``ZoneSettings()``).
        look_around: turn a full circle on arriving at an anchor (default off).
        relevance_table: relevance table file (default: the shipped one).
        fallback_threshold: cosine similarity above which the embedding fallback says relevant.
        target_first: rank zones recording the target first (default True).
        score: ``mean`` (default), ``sum`` or ``weighted`` (:func:`zone_relevance_scores`).
    """

    def __init__(
        self,
        settings: ZoneSettings | None = None,
        look_around: bool = False,
        relevance_table: str | None = None,
        fallback_threshold: float = 0.5,
        target_first: bool = True,
        score: str = "mean",
    ) -> None:
        if score not in SCORES:
            raise ValueError(f"LLMGreedyAgent: score={score!r}; expected one of {SCORES}")
        super().__init__(default_graphs(settings, use_prior=False), look_around)
        self.score = score
        self.vocab = vocabulary()
        self.relevance = llm_relevance(self.vocab, relevance_table, threshold=fallback_threshold)
        self.target_first = target_first

    def begin(self, env: ZoneNavEnv, seed: int) -> None:
        super().begin(env, seed)
        if tuple(env.graph.vocab) != self.vocab:
            raise ValueError(
                f"LLMGreedyAgent: the zone graph of {env.graph.scene} has a "
                f"vocabulary of {len(env.graph.vocab)} categories, the relevance "
                f"matrix {len(self.vocab)}; build both from the same scene file"
            )

    def scores(self, obs: ZoneObs) -> tuple[np.ndarray, np.ndarray]:
        """(K,) zone scores and (V,) A_G for this decision."""
        return zone_relevance_scores(
            self.relevance[obs.target], obs.features, obs.present, self.score
        )

    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        score, a_g = self.scores(obs)
        keys = [-score]
        if self.target_first:
            keys = [-obs.features[:, obs.target], *keys]
        self.info = {"scores": score, "affinity": a_g}
        fresh = obs.valid & ~obs.visited
        if fresh.any():
            return _first(fresh, [*keys, obs.anchor_dist])
        return search_fallback(obs, env, keys)


class OracleZoneAgent(ZoneAgent):
    r"""A privileged reference: knows every pose from which the target is visible and picks zones
    to see it with the fewest low-level actions.

    It stays fair to the zone-level setting: it acts only through zone choices (the same anchor
    walks and local searches, the same controller, the same step limit and strict Done), and
    knows only where the target can be seen, not the other agents' map. Each decision looks
    ``depth`` decisions ahead with :func:`~loat_graph.baselines.lookahead.simulate_decision` and
    takes the first zone of the sequence minimising

    .. math:: f = g + h, \qquad h = \begin{cases} 1 & \text{the sequence sees the target (Done)} \\
              d^*(p_\mathrm{end}) & \text{otherwise} \end{cases}

    with :math:`g` the sequence's actions and :math:`d^*` the shortest-path distance (Done
    included) from its last pose to a pose seeing the target, a lower bound on what remains
    (A*-style). The simple rule "walk to the zone of the nearest goal pose" is the depth-0 view of
    the same idea; looking ahead also credits walks that pass the target on the way, and avoids
    zones whose anchor does not see it. The lookahead assumes the exact detector (the
    default); with a noisy one it plans on the true visibility and the walks may end elsewhere.

    Args:
        settings: how zone graphs are built (default: ``ZoneSettings()``).
        look_around: turn a full circle on arriving at an anchor (default off).
        depth: decisions looked ahead (default 2; cost grows as K ** depth).
    """

    def __init__(
        self, settings: ZoneSettings | None = None, look_around: bool = False, depth: int = 2
    ) -> None:
        if depth < 1:
            raise ValueError(f"OracleZoneAgent: depth={depth} must be >= 1")
        super().__init__(default_graphs(settings, use_prior=False), look_around)
        self.depth = depth

    def begin(self, env: ZoneNavEnv, seed: int) -> None:
        super().begin(env, seed)
        self.goal = env.env.goal
        self.dist = env.env.world.distances(env.env.target).astype(np.float64)
        self.dist[self.dist < 0] = np.inf

    def _best(self, zenv: ZoneNavEnv, state: ZoneState, depth: int) -> tuple[float, int]:
        """(lowest f over sequences of ``depth`` decisions from ``state``, first zone)."""
        best = (np.inf, -1)
        for zone in np.flatnonzero(valid_zones(zenv, state)):
            out = simulate_decision(zenv, state, int(zone), self.goal)
            if out.sees is not None:
                f = out.state.steps - state.steps + 1.0
            elif out.truncated:
                f = np.inf
            elif depth > 1:
                f = out.state.steps - state.steps + self._best(zenv, out.state, depth - 1)[0]
            else:
                f = out.state.steps - state.steps + self.dist[out.state.pose]
            if f < best[0]:
                best = (f, int(zone))
        return best

    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        f, zone = self._best(env, ZoneState.of(env), self.depth)
        self.info = {"f": f}
        return zone if zone >= 0 else int(np.flatnonzero(obs.valid)[0])
