"""A pose model: the probability that a pose sees a category, from what the map records there.

The potential agent's network (:class:`~loat_graph.baselines.potential.PotentialModel`) applied
to **poses** instead of zones: at every pose it reads the categories the mapping run recorded
there (the pose's view through the map prior, ``ZoneGraph.recorded``: under ``landmarks`` no
pickupable object) and the room-type prior of the pose's zone. It is trained on the **train**
scenes' seen targets, with the poses' true visibility of the target as the label (ground truth
of train scenes, a training label only).

The file holds the model fit on every train scene and ``n_folds`` (3) models each fit without
one fold of them; a train scene's beliefs come from the model that did not see it (out-of-fold,
as in stacking), so a policy trained on train scenes meets beliefs as good as on a new room,
and every other scene's from the full model.

Its use (``target_prior=pose_model``, :meth:`loat_graph.policy.graphs.SceneGraphs.target_features`):
the zone's *target prior*, the per-zone scalar every zone agent reads as
``ZoneObs.prior_target``, becomes the mean over the zone's poses of this probability
(:func:`zone_pose_belief`) instead of the room-type prior's frequency of the target in the
matched prior zone. Both read only the map and the training scenes.

The model is shipped (``loat_graph/data/potential/pose.pt``) and rebuilt by
``python -m loat_graph.baselines.pose_belief --out loat_graph/data/potential/pose.pt``
(596 s on 2 cores, the file's ``meta["seconds"]``: the full model and the 3 out-of-fold ones,
120 poses drawn per train scene). With ``--per-scene 400`` the fits take 1,923 s (full) and
1,141-1,307 s (each fold) on one thread each; ``--jobs 2`` runs them two at a time (51 minutes
in all). docs/training.md, "Twelfth sweep", says what 400 poses change on val.
"""

from __future__ import annotations

import argparse
import hashlib
import multiprocessing as mp
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn

from loat_graph.paths import data_dir

#: categories scored per forward pass (bounds the activations: chunk x poses x 1157 floats).
CHUNK = 16


def default_pose_model_path() -> Path:
    return data_dir() / "potential" / "pose.pt"


def pose_views(graph, world) -> np.ndarray:  # noqa: ANN001 - ZoneGraph, World
    """(P, V) float32 the categories the mapping run recorded at every pose (the map, no ground
    truth beyond what the map prior records)."""
    return (world.visibility.categories & graph.recorded).astype(np.float32)


@torch.no_grad()
def pose_probabilities(
    model: nn.Module,
    graph,  # noqa: ANN001 - ZoneGraph
    prior: np.ndarray,
    views: np.ndarray,
    categories: np.ndarray,
) -> np.ndarray:
    """(C, P) the pose model's probability that each pose sees each of ``categories`` (C,).

    Shapes: prior (K, V) the room-type prior matched to the graph's zones, views (P, V)
    (:func:`pose_views`)."""
    categories = np.asarray(categories, np.int64)
    present = torch.from_numpy((graph.features > 0).any(0).copy())[None]  # (1, V)
    x = torch.from_numpy(np.ascontiguousarray(views, np.float32))[None]  # (1, P, V)
    out = np.empty((len(categories), graph.n_poses), np.float32)
    pose_prior = np.asarray(prior, np.float32)[graph.pose_zone]  # (P, V)
    for i in range(0, len(categories), CHUNK):
        c = categories[i : i + CHUNK]
        pt = torch.from_numpy(np.ascontiguousarray(pose_prior[:, c].T))
        logits = model(
            x.expand(len(c), -1, -1), present.expand(len(c), -1), torch.from_numpy(c), pt
        )
        out[i : i + len(c)] = torch.sigmoid(logits).numpy()
    return out


def target_pose_probabilities(graph, prior: np.ndarray, world) -> Callable[[int], np.ndarray]:  # noqa: ANN001
    """target index -> (P,) float32 :func:`pose_probabilities` of the shipped model for
    ``graph``'s scene (a train scene's out-of-fold one), with ``prior`` (K, V) the matched
    room-type prior: what the ``pose_model_ties`` and ``near`` walks read
    (:mod:`loat_graph.policy.walks`)."""
    model = load_pose_models().for_scene(graph.scene)[0]
    views: list[np.ndarray] = []

    def belief(t: int) -> np.ndarray:
        if not views:
            views.append(pose_views(graph, world))
        return pose_probabilities(model, graph, prior, views[0], np.array([int(t)]))[0]

    return belief


def zone_means(graph, p: np.ndarray) -> np.ndarray:  # noqa: ANN001 - ZoneGraph
    """(..., K) the mean of pose values ``p`` (..., P) over each zone's poses."""
    onehot = np.zeros((graph.n_poses, graph.n_zones), np.float64)
    onehot[np.arange(graph.n_poses), graph.pose_zone] = 1.0
    return (p @ onehot) / onehot.sum(0)


def zone_pose_belief(model: nn.Module, graph, prior: np.ndarray, world) -> np.ndarray:  # noqa: ANN001
    """(K, V) float32 for every category the mean over each zone's poses of the pose model's
    probability of seeing it: the ``pose_model`` target prior."""
    cats = np.arange(len(graph.vocab))
    p = pose_probabilities(model, graph, prior, pose_views(graph, world), cats)  # (V, P)
    return zone_means(graph, p).T.astype(np.float32)


FORMAT = "loat_graph.pose_model"


class PoseModels:
    """The shipped pose models: ``full`` and the out-of-fold ones (``folds``: train scene ->
    the index of the model fit without its fold); ``digest`` the sha256 of the file, ``meta``
    what the fit wrote there (its settings, val AUCs and seconds)."""

    def __init__(
        self,
        full: nn.Module,
        fold_models: list[nn.Module],
        folds: dict,
        digest: str,
        meta: dict | None = None,
    ):
        self.full, self.fold_models, self.folds, self.digest = full, fold_models, folds, digest
        self.meta = dict(meta or {})

    def for_scene(self, scene: str) -> tuple[nn.Module, str]:
        """(the model whose beliefs ``scene`` gets, its name: ``full`` or ``fold<i>``)."""
        f = self.folds.get(scene)
        return (self.full, "full") if f is None else (self.fold_models[f], f"fold{f}")


_MODELS: dict[tuple, PoseModels] = {}


def save_pose_models(full: nn.Module, fold_models: list[nn.Module], folds: dict, path, meta):  # noqa: ANN001
    from loat_graph.io import atomic_write

    doc = {
        "format": FORMAT,
        "full": full.state_dict(),
        "folds": [m.state_dict() for m in fold_models],
        "fold_of": dict(folds),
        "meta": meta,
    }
    return atomic_write(Path(path), lambda tmp: torch.save(doc, tmp))


def load_pose_models(path: str | Path | None = None) -> PoseModels:
    """The pose models loaded once per process and file version (``weights_only``; a file
    rewritten since is read again); a missing or foreign file is an error naming it."""
    from loat_graph.baselines.potential import model_from_state as model
    from loat_graph.baselines.potential import read_model_file

    path = Path(path) if path is not None else default_pose_model_path()
    stat = path.stat() if path.exists() else None
    key = (str(path.resolve()), stat and (stat.st_mtime_ns, stat.st_size))
    if key not in _MODELS:
        doc = read_model_file(path, FORMAT, "pose model file", "loat_graph.baselines.pose_belief")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        folds = {str(k): int(v) for k, v in doc["fold_of"].items()}
        _MODELS[key] = PoseModels(
            model(doc["full"]), [model(d) for d in doc["folds"]], folds, digest, doc.get("meta")
        )
    return _MODELS[key]


def walk_goal_poses(graph, p: np.ndarray) -> np.ndarray:  # noqa: ANN001 - ZoneGraph
    """(..., K) int64 each zone's member pose of highest pose value ``p`` (..., P), e.g. the pose
    model's probabilities for one or more categories; ties go to the zone's anchor, then to the
    lowest pose id."""
    p = np.asarray(p)
    lead = p.shape[:-1]
    flat = p.reshape(-1, graph.n_poses)
    goals = np.empty((len(flat), graph.n_zones), np.int64)
    for z in range(graph.n_zones):
        members = np.flatnonzero(graph.pose_zone == z)
        anchor = int(graph.anchor_pose[z])
        q = flat[:, members]  # (C, M)
        best = q == q.max(1, keepdims=True)
        first = members[best.argmax(1)]
        at_anchor = best[:, np.flatnonzero(members == anchor)[0]] if anchor in members else False
        goals[:, z] = np.where(at_anchor, anchor, first)
    return goals.reshape(*lead, graph.n_zones)


def pose_walk_goals(model: nn.Module, graph, prior: np.ndarray, world) -> np.ndarray:  # noqa: ANN001
    """(K, V) int64 for every category the pose of each zone the pose model rates most likely to
    see it (:func:`walk_goal_poses`): the ``walk_goal=pose_model`` walk goals."""
    cats = np.arange(len(graph.vocab))
    p = pose_probabilities(model, graph, prior, pose_views(graph, world), cats)  # (V, P)
    return walk_goal_poses(graph, p).T.copy()


def pose_inputs_digest(
    graph,  # noqa: ANN001 - ZoneGraph
    prior: np.ndarray,
    world,  # noqa: ANN001 - World
    model_path=None,  # noqa: ANN001
    anchors: bool = True,
) -> tuple[str, nn.Module]:
    """(a sha256 hex digest of what the pose model's results for ``graph``'s scene are computed
    from: the model file and which model, the map's views, the zones (and, with ``anchors``, the
    anchors) and the matched prior; the model): the key of this module's disk caches and of the
    walk tables' (:mod:`loat_graph.policy.walks`)."""
    models = load_pose_models(model_path)
    model, which = models.for_scene(graph.scene)
    views = pose_views(graph, world)
    h = hashlib.sha256(f"{models.digest}:{which}".encode())
    arrays = [views, graph.pose_zone.astype(np.int64), np.asarray(prior, np.float32)]
    if anchors:
        arrays.append(np.asarray(graph.anchor_pose, np.int64))
    for arr in arrays:
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest(), model


def _cache_path(kind: str, graph, prior: np.ndarray, world, model_path) -> tuple[Path, nn.Module]:  # noqa: ANN001
    """The cache file of one of this module's per-scene results (:func:`pose_inputs_digest`)."""
    from loat_graph.paths import cache_dir

    # the anchors are kept out of the belief's key, so its existing files stay valid
    digest, model = pose_inputs_digest(graph, prior, world, model_path, kind != "pose_belief")
    return cache_dir() / kind / f"{graph.scene}-{digest[:16]}.npz", model


def _cached_pose_results(graph, prior: np.ndarray, world, model_path=None):  # noqa: ANN001
    """(:func:`zone_pose_belief`, :func:`pose_walk_goals`) of the shipped (or given) models, each
    cached on disk; a miss of either computes the pose probabilities once and writes both."""
    from loat_graph.io import cached_array

    path_b, model = _cache_path("pose_belief", graph, prior, world, model_path)
    path_g, _ = _cache_path("walk_goals", graph, prior, world, model_path)
    memo: dict[str, np.ndarray] = {}

    def probs() -> np.ndarray:  # (V, P)
        if "p" not in memo:
            cats = np.arange(len(graph.vocab))
            memo["p"] = pose_probabilities(model, graph, prior, pose_views(graph, world), cats)
        return memo["p"]

    shape = (graph.n_zones, len(graph.vocab))
    belief = cached_array(
        path_b,
        lambda: zone_means(graph, probs()).T.astype(np.float32),
        shape,
        np.float32,
        "pose-belief",
        key="belief",
    )
    goals = cached_array(
        path_g,
        lambda: walk_goal_poses(graph, probs()).T.copy(),
        shape,
        np.int64,
        "walk-goal",
        key="goals",
        checksum=True,  # pose ids are integers: a damaged file could still look valid
    )
    return belief, goals


def cached_zone_pose_belief(graph, prior: np.ndarray, world, model_path=None) -> np.ndarray:  # noqa: ANN001
    """:func:`zone_pose_belief` with the shipped (or given) models (a train scene's out-of-fold
    one, :meth:`PoseModels.for_scene`), cached on disk keyed by a digest of the model file and
    which model, the map's views, the zones and the matched prior; a damaged or unreadable
    cache file is rebuilt with one warning. Computing it caches :func:`cached_pose_walk_goals`
    too (the same pose probabilities)."""
    return _cached_pose_results(graph, prior, world, model_path)[0]


def cached_pose_walk_goals(graph, prior: np.ndarray, world, model_path=None) -> np.ndarray:  # noqa: ANN001
    """:func:`pose_walk_goals` with the shipped (or given) models, cached on disk as
    :func:`cached_zone_pose_belief` (its key also holds the anchors), with a sha256 of the
    table; a damaged, stale or unreadable file is rebuilt with one warning."""
    return _cached_pose_results(graph, prior, world, model_path)[1]


def scene_pose_result(what: str, graph, prior: np.ndarray, world, cache: bool = True):  # noqa: ANN001, ANN201
    """The scene's ``belief`` (:func:`zone_pose_belief`) or ``goals`` (:func:`pose_walk_goals`)
    from the shipped models (a train scene's out-of-fold one); ``cache``: through the disk
    cache (:func:`cached_zone_pose_belief`, :func:`cached_pose_walk_goals`)."""
    if what not in ("belief", "goals"):
        raise ValueError(f"scene_pose_result: what={what!r}, expected belief or goals")
    if cache:
        return _cached_pose_results(graph, prior, world)[0 if what == "belief" else 1]
    model = load_pose_models().for_scene(graph.scene)[0]
    return (zone_pose_belief if what == "belief" else pose_walk_goals)(model, graph, prior, world)


def pose_training_set(
    graphs,  # noqa: ANN001 - SceneGraphs
    split: str,
    targets: tuple[str, ...],
    per_scene: int,
    seed: int,
    keep=None,  # noqa: ANN001 - Container[str] | None
):
    """(views (M, n, V), present (M, V), target (M,), prior (M, n), label (M, n)) over every
    (scene, eligible target) pair of ``split`` (only the scenes in ``keep`` when given),
    n = ``per_scene`` poses drawn per scene; labels are the poses' true visibility of the target
    (train scenes: a training label). The draws do not depend on ``keep``."""
    from loat_graph.scenes import load_scenes, vocabulary
    from loat_graph.sim.world import load_world

    rng = np.random.default_rng(seed)
    vocab = vocabulary()
    cols: list[list] = [[], [], [], [], []]
    for scene in load_scenes(split=split):
        g, prior = graphs.get(scene.name)
        idx = rng.choice(g.n_poses, min(per_scene, g.n_poses), replace=False)
        if keep is not None and scene.name not in keep:
            continue
        world = load_world(scene.name)
        views = pose_views(g, world)
        present = (g.features > 0).any(0)
        for t in world.eligible_categories():
            if t not in targets:
                continue
            ti = vocab.index(t)
            row = (views[idx], present, ti, prior[g.pose_zone[idx], ti], world.goal_mask(t)[idx])
            for c, v in zip(cols, row, strict=True):
                c.append(v)
    dtypes = (torch.float32, torch.bool, torch.long, torch.float32, torch.float32)
    return tuple(
        torch.tensor(np.stack(c) if i != 2 else np.array(c), dtype=d)
        for i, (c, d) in enumerate(zip(cols, dtypes, strict=True))
    )


def fold_assignment(n_folds: int) -> dict[str, int]:
    """Train scene -> fold: the sorted train scene names dealt round-robin (every fold holds
    every room type)."""
    from loat_graph.scenes import load_scenes

    names = sorted(s.name for s in load_scenes(split="train"))
    return {n: i % n_folds for i, n in enumerate(names)}


def train_pose_model(
    epochs: int = 200,
    per_scene: int = 120,
    seed: int = 0,
    suite: str = "study",
    keep=None,  # noqa: ANN001 - Container[str] | None: the train scenes to fit on (None: all)
) -> tuple[nn.Module, dict]:
    """Fit the pose model on the train scenes' seen targets (full-batch Adam, BCE, as the
    potential model); report the mean per-(scene, target) pose AUC on the val scenes."""
    from loat_graph.affinity import CachedEncoder
    from loat_graph.baselines.potential import PotentialModel, fit_bce, rank_auc
    from loat_graph.baselines.zone_agents import llm_relevance
    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.scenes import vocabulary
    from loat_graph.suites import load_suite

    torch.manual_seed(seed)
    graphs = SceneGraphs(ZoneSettings(), use_prior=True)
    vocab = vocabulary()
    emb = torch.from_numpy(CachedEncoder("all-MiniLM-L6-v2").embed(list(vocab)))
    model = PotentialModel(emb, torch.from_numpy(llm_relevance(vocab)))
    seen = load_suite(suite).seen
    tr = pose_training_set(graphs, "train", seen, per_scene, seed, keep)
    va = pose_training_set(graphs, "val", seen, per_scene, seed)
    loss = fit_bce(model, tr[:4], tr[4], epochs)
    model.eval()
    with torch.no_grad():
        logits = model(*va[:4]).numpy()
    labels = va[4].numpy()
    per = [rank_auc(a, b) for a, b in zip(logits, labels, strict=True) if 0 < b.sum() < len(b)]
    meta = {
        "epochs": epochs,
        "per_scene": per_scene,
        "seed": seed,
        "suite": suite,
        "train_loss": loss,
        "pairs_train": len(tr[2]),
        "pairs_val": len(va[2]),
        "val_pose_auc": float(np.mean(per)),
    }
    return model, meta


def _fit_state(job: tuple) -> tuple[dict, dict]:  # noqa: ANN001 - (epochs, per_scene, seed, keep, suite)
    """One fit in a worker process of :func:`build_pose_models` (one torch thread)."""
    torch.set_num_threads(1)
    model, meta = train_pose_model(*job[:3], suite=job[4], keep=job[3])
    return model.state_dict(), meta


def build_pose_models(
    epochs: int = 200,
    per_scene: int = 120,
    seed: int = 0,
    n_folds: int = 3,
    jobs: int = 1,
    suite: str = "study",
) -> tuple[nn.Module, list[nn.Module], dict[str, int], dict]:
    """The full model and the ``n_folds`` out-of-fold ones, with their fold assignment and
    metadata (each model's val pose AUC). ``jobs`` > 1 fits them in that many processes of one
    torch thread each (every fit seeds itself, so the order does not matter; one thread instead
    of torch's default may change the weights by float rounding). ``suite``: the suite whose
    ``seen`` classes the models are fit on (the shipped models: ``study``; ``study_holdout``
    leaves its held-out classes out, so that they are new to the pose model as well)."""
    from loat_graph.baselines.potential import model_from_state

    folds = fold_assignment(n_folds)
    keeps = [None] + [{n for n, i in folds.items() if i != f} for f in range(n_folds)]
    runs = [(epochs, per_scene, seed, keep, suite) for keep in keeps]
    if jobs > 1:
        with mp.get_context("fork").Pool(min(jobs, len(runs))) as pool:
            fits = [(model_from_state(sd), m) for sd, m in pool.map(_fit_state, runs, 1)]
    else:
        fits = [train_pose_model(*run[:3], suite=suite, keep=run[3]) for run in runs]
    (full, meta), rest = fits[0], fits[1:]
    meta.update(
        n_folds=n_folds,
        fold_val_pose_auc=[m["val_pose_auc"] for _, m in rest],
        fold_pairs_train=[m["pairs_train"] for _, m in rest],
    )
    if jobs > 1:
        meta["jobs"] = jobs
    return full, [m for m, _ in rest], folds, meta


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Train the pose models on the train scenes.")
    ap.add_argument("--out", type=Path, default=default_pose_model_path())
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--per-scene", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--folds", type=int, default=3)
    ap.add_argument(
        "--suite",
        default="study",
        help="fit on this suite's seen classes (study_holdout: its held-out classes left out)",
    )
    ap.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="fit the full and out-of-fold models in this many processes (one thread each)",
    )
    args = ap.parse_args(argv)
    if args.folds < 2:
        ap.error(f"--folds {args.folds}: need at least 2")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: need at least 1")
    from loat_graph.suites import load_suite

    load_suite(args.suite)  # an unknown suite fails here, before any fit
    t0 = time.time()
    full, fold_models, folds, meta = build_pose_models(
        args.epochs, args.per_scene, args.seed, args.folds, args.jobs, args.suite
    )
    meta["seconds"] = round(time.time() - t0, 1)
    save_pose_models(full, fold_models, folds, args.out, meta)
    print(f"wrote {args.out}: " + ", ".join(f"{k} {v}" for k, v in meta.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
