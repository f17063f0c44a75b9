"""A supervised potential agent in the manner of PONI (Ramakrishnan et al. 2022): no RL, no
privileged input at test time.

A small model, trained on the **train** scenes only, predicts for every zone and target the
probability that going to the zone (walking to it and searching it) brings the target into view,
from what the agent's map holds about the zone: the mean embedding of the objects it records,
that embedding against the target's, the zone's recorded frequency of the target, the room-type
prior's frequency of the target in the matched prior zone, the LLM table's evidence for the
target and how many objects it records. Labels come from the ground truth of train scenes
(``ZoneGraph.full_features[k, t] > 0``: some pose of zone k sees the target); the input is only
what ``ZoneObs`` gives.

Agents (``loat-eval agent=potential`` / ``agent=potential_lookahead``):

- ``potential``: the unvisited valid zone with the highest p_k / (d_k + c), d_k the actions to
  its anchor, c a constant cost of searching it (probability per expected action cost); once all
  are visited, the local search of the best zone (``search_fallback``).
- ``potential_searched`` (``search_update``): the valid zone with the highest belief per
  expected action cost, the belief updated by Bayes' rule on the episode's search of each zone
  (``loat_graph.policy.model.searched_belief_score``, the rule a policy with
  ``model.rule_prior`` starts from); no stage of unvisited zones first: a half-searched zone
  competes with the unvisited ones on what is left of its belief.
- ``potential_lookahead``: the first zone of the two-zone sequence (a, b) with the lowest
  expected cost d_a + (1 - p_a) (d_ab + (1 - p_b) H) (independent zones, H the expected cost
  once both failed), d_ab the anchor-to-anchor actions of the zone graph.

The model is shipped (``loat_graph/data/potential/potential.pt``) and rebuilt by
``python -m loat_graph.baselines.potential --out loat_graph/data/potential/potential.pt``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from loat_graph.affinity import CachedEncoder
from loat_graph.baselines.zone_agents import llm_relevance, search_fallback
from loat_graph.graph import ZoneSettings
from loat_graph.io import atomic_write
from loat_graph.paths import data_dir
from loat_graph.policy.agent import ZoneAgent
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.model import RULE_SEARCH_COST, searched_belief_score
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneObs
from loat_graph.scenes import load_scenes, vocabulary

FORMAT = "loat_graph.potential"
N_ZONE_SCALARS = 4
BELIEFS = ("zone_model", "pose_model")


def default_model_path() -> Path:
    return data_dir() / "potential" / "potential.pt"


class PotentialModel(nn.Module):
    """p(target seen | go to zone) from the zone's map entries.

    Shapes: features (B, K, V) zone features, present (B, V) bool, target (B,) long, prior_target
    (B, K) -> logits (B, K).
    """

    def __init__(self, embeddings: torch.Tensor, relevance: torch.Tensor, hidden: int = 64) -> None:
        super().__init__()
        d = embeddings.shape[1]
        self.register_buffer("embeddings", embeddings.float())
        self.register_buffer("relevance", relevance.float())
        self.net = nn.Sequential(
            nn.Linear(3 * d + N_ZONE_SCALARS + 1, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    def forward(
        self,
        features: torch.Tensor,
        present: torch.Tensor,
        target: torch.Tensor,
        prior_target: torch.Tensor,
    ) -> torch.Tensor:
        member = (features > 0).float()  # (B, K, V)
        count = member.sum(-1, keepdim=True)  # (B, K, 1)
        e = member @ self.embeddings / count.clamp_min(1.0)  # (B, K, D)
        t = self.embeddings[target][:, None, :].expand_as(e)  # (B, K, D)
        rel = self.relevance[target] * present.float()  # (B, V)
        evidence = features @ (rel / rel.sum(-1, keepdim=True).clamp_min(1.0))[:, :, None]
        f_t = torch.gather(features, 2, target[:, None, None].expand(-1, features.shape[1], 1))
        x = torch.cat(
            [
                e,
                e * t,
                t,
                f_t,
                prior_target[..., None],
                evidence * 10.0,
                count / 10.0,
                (count == 0).float(),
            ],
            -1,
        )
        return self.net(x).squeeze(-1)


def training_set(graphs: SceneGraphs, split: str, targets: tuple[str, ...] | None = None):
    """(features (M, K, V), present (M, V), target (M,), prior (M, K), label (M, K)) over every
    (scene, eligible target) pair of ``split``, from the offline zone graphs (the map an agent
    starts an episode with); labels from the ground truth ``full_features``."""
    from loat_graph.sim.world import load_world

    vocab = vocabulary()
    feats, pres, tgts, priors, labels = [], [], [], [], []
    for scene in load_scenes(split=split):
        g, prior = graphs.get(scene.name)
        world = load_world(scene.name)
        for t in world.eligible_categories():
            if targets is not None and t not in targets:
                continue
            ti = vocab.index(t)
            feats.append(g.features)
            pres.append((g.features > 0).any(0))
            tgts.append(ti)
            priors.append(prior[:, ti])
            labels.append(g.full_features[:, ti] > 0)
    return (
        torch.tensor(np.stack(feats), dtype=torch.float32),
        torch.tensor(np.stack(pres)),
        torch.tensor(tgts),
        torch.tensor(np.stack(priors), dtype=torch.float32),
        torch.tensor(np.stack(labels), dtype=torch.float32),
    )


def rank_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """The ROC AUC of ``scores`` against binary ``labels`` by the rank-sum formula (ties by
    order of appearance)."""
    order = np.argsort(scores)
    ranks = np.empty(len(scores))
    ranks[order] = np.arange(1, len(scores) + 1)
    pos = labels > 0.5
    n_pos, n_neg = pos.sum(), (~pos).sum()
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / max(n_pos * n_neg, 1))


def train_potential(
    epochs: int = 300, seed: int = 0, suite: str = "study", settings: ZoneSettings | None = None
) -> tuple[PotentialModel, dict]:
    """Fit the model on the train scenes' seen targets (full-batch Adam, BCE); report AUC on
    the val scenes."""
    from loat_graph.suites import load_suite

    torch.manual_seed(seed)
    graphs = SceneGraphs(settings or ZoneSettings(), use_prior=True)
    vocab = vocabulary()
    emb = torch.from_numpy(CachedEncoder("all-MiniLM-L6-v2").embed(list(vocab)))
    rel = torch.from_numpy(llm_relevance(vocab))
    model = PotentialModel(emb, rel)
    seen = load_suite(suite).seen
    tr = training_set(graphs, "train", seen)
    va = training_set(graphs, "val", seen)
    loss = fit_bce(model, tr[:4], tr[4], epochs)
    loss_fn = nn.BCEWithLogitsLoss()
    with torch.no_grad():
        out = {
            "train_loss": loss,
            "pairs_train": len(tr[2]),
            "pairs_val": len(va[2]),
            "val_loss": float(loss_fn(model(*va[:4]), va[4])),
            "val_auc": rank_auc(model(*va[:4]).reshape(-1).numpy(), va[4].reshape(-1).numpy()),
            "train_auc": rank_auc(model(*tr[:4]).reshape(-1).numpy(), tr[4].reshape(-1).numpy()),
        }
    return model, out


def save_potential(model: PotentialModel, path: str | Path, meta: dict) -> Path:
    doc = {"format": FORMAT, "state": model.state_dict(), "meta": meta}
    return atomic_write(Path(path), lambda tmp: torch.save(doc, tmp))


def read_model_file(path: Path, fmt: str, what: str, module: str) -> dict:
    """The dict saved in a shipped model file (``weights_only``); a missing file or one of
    another format is an error naming it and, for a missing one, the command that builds it."""
    if not path.exists():
        raise FileNotFoundError(
            f"{what} {path} not found; build it with `python -m {module} --out PATH`"
        )
    doc = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise ValueError(f"{path}: not a loat_graph {what}")
    return doc


def model_from_state(state: dict) -> PotentialModel:
    """A ``PotentialModel`` (eval mode) from its ``state_dict``."""
    model = PotentialModel(state["embeddings"], state["relevance"])
    model.load_state_dict(state)
    return model.eval()


def fit_bce(model: nn.Module, inputs: tuple, labels: torch.Tensor, epochs: int) -> float:
    """Full-batch Adam (lr 3e-3, weight decay 1e-5) on the BCE of ``model(*inputs)`` against
    ``labels``; returns the last loss."""
    opt = torch.optim.Adam(model.parameters(), lr=3e-3, weight_decay=1e-5)
    loss_fn = nn.BCEWithLogitsLoss()
    for _ in range(epochs):
        opt.zero_grad()
        loss = loss_fn(model(*inputs), labels)
        loss.backward()
        opt.step()
    return loss.item()


def load_potential(path: str | Path | None = None) -> PotentialModel:
    path = Path(path) if path is not None else default_model_path()
    doc = read_model_file(path, FORMAT, "potential model", "loat_graph.baselines.potential")
    return model_from_state(doc["state"])


class PotentialAgent(ZoneAgent):
    """Zones by predicted probability per expected action cost (see the module docstring).

    Args:
        settings: how zone graphs are built (default ``ZoneSettings()``).
        look_around: turn a full circle on arriving at an anchor (default off).
        model: path of the potential model (default: the shipped one).
        search_cost: actions c added to each zone's walk (the cost of searching it; 1000, which
            ranks zones by probability first, chosen on val; conf/agent/potential*.yaml).
        lookahead: 0 (greedy) or 1 (two-zone expected cost).
        failure_cost: H, the expected actions once the looked-ahead zones failed (200).
        belief: where p_k comes from: ``zone_model`` (default), this module's model of the
            zone's map entries, or ``pose_model``, the zone's target prior under
            ``target_prior=pose_model`` (the mean over its poses of the pose model's
            probability of seeing the target, :mod:`loat_graph.baselines.pose_belief`).
        search_update: score every valid zone by ``searched_belief_score`` (its belief updated
            on the share of its cells already reached, per expected action cost; the search
            cost is then the rule prior's ``RULE_SEARCH_COST``) instead of the unvisited zones
            by p_k / (d_k + c) first (default off).
    """

    def __init__(
        self,
        settings: ZoneSettings | None = None,
        look_around: bool = False,
        model: str | None = None,
        search_cost: float = RULE_SEARCH_COST,
        lookahead: int = 0,
        failure_cost: float = 200.0,
        belief: str = "zone_model",
        search_update: bool = False,
    ) -> None:
        if lookahead not in (0, 1):
            raise ValueError(f"PotentialAgent: lookahead={lookahead} must be 0 or 1")
        if belief not in BELIEFS:
            raise ValueError(
                f"PotentialAgent: belief={belief!r}: expected one of {', '.join(BELIEFS)}"
            )
        if search_update and (lookahead or search_cost != RULE_SEARCH_COST):
            raise ValueError(
                f"PotentialAgent: search_update scores zones by the rule prior's own cost "
                f"(search_cost={RULE_SEARCH_COST:g}, no lookahead); got lookahead={lookahead}, "
                f"search_cost={search_cost:g}"
            )
        target_prior = "pose_model" if belief == "pose_model" else "room"
        graphs = SceneGraphs(settings or ZoneSettings(), use_prior=True, target_prior=target_prior)
        super().__init__(graphs, look_around)
        self.belief = belief
        self.model = load_potential(model) if belief == "zone_model" else None
        self.search_cost, self.lookahead, self.failure_cost = search_cost, lookahead, failure_cost
        self.search_update = bool(search_update)

    @torch.no_grad()
    def probabilities(self, obs: ZoneObs) -> np.ndarray:
        """(K,) p_k for this decision."""
        if self.belief == "pose_model":
            return np.asarray(obs.prior_target, np.float64).copy()
        logits = self.model(
            torch.from_numpy(np.asarray(obs.features, np.float32))[None],
            torch.from_numpy(obs.present)[None],
            torch.tensor([obs.target]),
            torch.from_numpy(obs.prior_target)[None],
        )
        return torch.sigmoid(logits[0]).numpy().astype(np.float64)

    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        p = self.probabilities(obs)
        self.info = {"p": p}
        if self.search_update:
            score = searched_belief_score(
                torch.from_numpy(p.astype(np.float32)),
                torch.from_numpy(np.asarray(obs.coverage, np.float32)),
                torch.from_numpy(np.asarray(obs.anchor_dist, np.float32)),
            ).masked_fill(~torch.from_numpy(obs.valid), float("-inf"))
            return int(score.argmax())
        d = obs.anchor_dist * 100.0 + self.search_cost  # (K,) expected actions
        fresh = obs.valid & ~obs.visited
        if not fresh.any():
            return search_fallback(obs, env, [-p])
        cand = np.flatnonzero(fresh)
        if self.lookahead == 0 or len(cand) == 1:
            score = p[cand] / d[cand]
            return int(cand[np.lexsort((cand, -np.round(score, 9)))[0]])
        path = env.graph.path_length.astype(np.float64) + self.search_cost  # (K, K)
        best, zone = np.inf, int(cand[0])
        for a in cand:
            rest = [b for b in cand if b != a]
            tail = min(
                (path[a, b] + (1 - p[b]) * self.failure_cost for b in rest),
                default=self.failure_cost,
            )
            cost = d[a] + (1 - p[a]) * tail
            if cost < best - 1e-9:
                best, zone = cost, int(a)
        return zone


def main() -> None:
    ap = argparse.ArgumentParser(description="Train the potential agent's model on train scenes.")
    ap.add_argument("--out", type=Path, default=default_model_path())
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.time()
    model, meta = train_potential(args.epochs, args.seed)
    meta.update(epochs=args.epochs, seed=args.seed, seconds=time.time() - t0)
    save_potential(model, args.out, meta)
    print(
        f"wrote {args.out}: "
        + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in meta.items())
    )


if __name__ == "__main__":
    main()
