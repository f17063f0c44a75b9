"""The A3C trainer: builds everything from a typed ``RunConfig``, runs the workers on the chosen
backend, and watches the run (progress bar, logs, validation, checkpoints, resume, faults)."""

from __future__ import annotations

import copy
import functools
import json
import logging
import queue as queue_mod
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.multiprocessing as mp
from tqdm import tqdm

from loat_graph.a3c.config import A2CConfig, RunConfig, detector_config
from loat_graph.a3c.logger import RunLogger
from loat_graph.a3c.method import Method, load_method
from loat_graph.a3c.process import die_with_parent
from loat_graph.a3c.shared_optim import SharedAdam
from loat_graph.a3c.worker import NonFiniteLoss, RolloutStats, worker_seed
from loat_graph.episodes import EpisodeSampler, load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.host import host_info
from loat_graph.io import atomic_write_json, atomic_write_text, clean_stale_temps
from loat_graph.metrics import summarize
from loat_graph.numerics import use_numerics
from loat_graph.policy.checkpoint import read_checkpoint, save_checkpoint
from loat_graph.scenes import load_scenes
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world
from loat_graph.suites import load_suite

log = logging.getLogger(__name__)


class TrainingStopped(RuntimeError):
    """The run stopped on a fault it cannot go on from (a non-finite loss, a worker that kept
    dying); the message names the decision and the last good checkpoint."""


@dataclass
class TrainSetup:
    cfg: RunConfig
    method: Method
    model: torch.nn.Module
    worlds: list
    targets: tuple[str, ...]
    val_episodes: list


def setup(cfg: RunConfig) -> TrainSetup:
    """Everything a run needs, built (and checked) before any worker starts.

    ``cfg.detector`` is the detector of the training episodes and of validation
    (``conf/detector``, default exact): the zone method's batched validation keys each val
    episode's noise by ``episode_seed(0, id)``, as ``loat-eval split=val`` does.
    """
    d = cfg.detector
    if (d.miss_prob or d.false_positive_prob) and isinstance(cfg.algo, A2CConfig):
        raise ValueError(
            f"detector.miss_prob / detector.false_positive_prob (legacy per-call noise) need "
            f"algo=a3c: algo={cfg.algo.name} steps the batched VecZoneEnv, which batches the "
            "noise model (detector=realistic|harsh) only"
        )
    suite = load_suite(cfg.suite)
    method = load_method(cfg)
    worlds = [load_world(s.name, cfg.detector) for s in load_scenes(split="train")]
    val = validation_episodes(cfg)
    method.prepare(worlds, val)
    model = method.build_model()
    EpisodeSampler(worlds, suite.seen)  # raises now if no pair is eligible
    return TrainSetup(cfg, method, model, worlds, suite.seen, val)


def validation_episodes(cfg: RunConfig) -> list:
    """The run's val episodes: ``val_suites``' val lists (the run's suite's by default), thinned
    to ``val_episodes`` spread over them."""
    val = [
        e
        for name in (cfg.val_suites or (load_suite(cfg.suite).name,))
        for e in load_episodes(suite_episode_file(name, "val"))
    ]
    return _spread(val, cfg.val_episodes) if cfg.val_episodes else val


def _detector_text(d: DetectorConfig) -> str:
    """A detector in one line: its noise model's settings (or exact), and what else differs
    from the protocol's geometry."""
    other = {
        k: v for k, v in asdict(d).items() if k != "noise" and v != getattr(DetectorConfig(), k)
    }
    text = "the exact detector" if d.noise is None else f"detector noise {asdict(d.noise)}"
    return text + (f" and {other}" if other else "")


def _spread(episodes: list, n: int) -> list:
    """n episodes spread evenly over the list (every room type keeps its share)."""
    if n >= len(episodes):
        return episodes
    step = len(episodes) / n
    return [episodes[int(i * step)] for i in range(n)]


def evaluate_policy(method: Method, model: torch.nn.Module, episodes: list) -> dict:
    """Greedy evaluation of a copy of ``model`` (validation: the val split only, under the
    run's detector, episode seeds as ``loat-eval``'s with seed 0); batched where the method can
    (``evaluate_batched``, the same outcomes as its agent's)."""
    batched = getattr(method, "evaluate_batched", None)
    if batched is not None:
        return summarize(batched(copy.deepcopy(model), episodes), n_boot=0)
    agent = method.make_agent(copy.deepcopy(model), deterministic=True)
    detector = method.cfg.detector
    return summarize(run_episodes(agent, episodes, detector=detector, progress=False), n_boot=0)


class Run:
    """Counters, logging, validation and checkpoints shared by every backend (the local and
    synchronous backends here, Ray's in ``ray_backend``).

    Creating it removes the temporary files that killed writers left in ``out_dir``;
    :meth:`restore` continues from ``last.pt`` (``resume=true``); :meth:`start` writes
    ``config.json`` and opens the log, whose rows after the start's decision count are dropped.
    """

    def __init__(self, s: TrainSetup, optimizer: torch.optim.Optimizer) -> None:
        self.s, self.cfg, self.opt = s, s.cfg, optimizer
        self.out = Path(self.cfg.out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        clean_stale_temps(self.out)
        self.counters = {"decisions": 0, "episodes": 0, "updates": 0, "wall_s": 0.0}
        #: A2C/PPO: rank 0's seconds per phase in this session (``SyncTrainer.seconds``).
        self.phase_seconds: dict[str, float] = {}
        self.best_val = -1.0
        self.recent: deque = deque(maxlen=100)
        self.stats_window: list[RolloutStats] = []
        self.next_eval = self.cfg.eval_every
        self.next_ckpt = self.cfg.checkpoint_every
        self.t0 = time.time()
        self.history: list[dict] = []

    # -- checkpoints -------------------------------------------------------------------------
    def save(self, name: str) -> Path:
        self.counters["wall_s"] = self._wall()
        return save_checkpoint(
            self.out / name,
            self.s.model,
            self.s.method.architecture(self.s.model),
            self.cfg.to_dict(),
            self.counters,
            self.opt,
            {"best_val_spl": self.best_val, "history": self.history},
        )

    def restore(self) -> bool:
        path = self.out / "last.pt"
        if not (self.cfg.resume and path.exists()):
            return False
        doc = read_checkpoint(path)
        trained = detector_config(doc.get("config", {}).get("detector"))
        if trained != self.cfg.detector:
            raise ValueError(
                f"{path}: detector: the run was trained with {_detector_text(trained)}, this "
                f"resume asks for {_detector_text(self.cfg.detector)}; resume with the same "
                "detector= or choose another out_dir"
            )
        config = doc.get("config", {})
        for key, before in (
            ("target_prior", "room"),
            ("walk_goal", "anchor"),
            ("numerics", "native"),
        ):
            trained, now = config.get(key, before), getattr(self.cfg, key, before)
            if trained != now:
                raise ValueError(
                    f"{path}: {key}: the run was trained with {key}={trained}, this resume asks "
                    f"for {key}={now}; resume with the same {key}= or choose another out_dir"
                )
        if doc["architecture"] != self.s.method.architecture(self.s.model):
            raise ValueError(
                f"{path}: checkpoint architecture {doc['architecture']} differs from "
                f"the config's {self.s.method.architecture(self.s.model)}; resume the "
                "same experiment or choose another out_dir"
            )
        self.s.model.load_state_dict(doc["model"])
        if doc.get("optimizer"):
            self.opt.load_state_dict(doc["optimizer"])
        self.counters.update(doc["counters"])
        self.best_val = float(doc.get("best_val_spl", -1.0))
        self.history = list(doc.get("history", []))
        every = max(self.cfg.eval_every, 1)  # RunConfig refuses 0; never a ZeroDivisionError
        self.next_eval = (self.counters["decisions"] // every + 1) * every
        self.next_ckpt = self.counters["decisions"] + self.cfg.checkpoint_every
        log.info("resumed %s at %d decisions", path, self.counters["decisions"])
        print(f"resumed from {path} at {self.counters['decisions']} decisions")
        return True

    def _wall(self) -> float:
        return float(self.counters.get("wall_s_base", 0.0)) + time.time() - self.t0

    # -- progress ------------------------------------------------------------------------------
    def on_stats(self, st: RolloutStats) -> None:
        self.counters["decisions"] += st.decisions
        self.counters["updates"] += 1
        self.counters["episodes"] += len(st.episodes)
        self.recent.extend(st.episodes)
        self.stats_window.append(st)
        if self.bar is not None:
            self.bar.update(st.decisions)
            if self.recent:
                sr = sum(e["success"] for e in self.recent) / len(self.recent)
                self.bar.set_postfix(
                    ep=self.counters["episodes"],
                    sr=f"{sr:.2f}",
                    dps=f"{self.decisions_this_session() / max(self._elapsed(), 1e-9):.0f}",
                )
        if sum(len(x.episodes) for x in self.stats_window) >= self.cfg.log_every_episodes:
            self.log_row()

    def _elapsed(self) -> float:
        return time.time() - self.t0

    def decisions_this_session(self) -> int:
        return self.counters["decisions"] - self.start_decisions

    def log_row(self, extra: dict | None = None) -> None:
        w = self.stats_window or []
        eps = [e for x in w for e in x.episodes]
        n = max(len(w), 1)
        row = {**self.counters, "wall_s": self._wall()}
        if w:
            row.update(
                loss=sum(x.loss for x in w) / n,
                policy_loss=sum(x.policy_loss for x in w) / n,
                value_loss=sum(x.value_loss for x in w) / n,
                entropy=sum(x.entropy for x in w) / n,
                gamma=sum(x.gamma for x in w) / n,
            )
        if eps:
            row.update(
                train_sr=sum(e["success"] for e in eps) / len(eps),
                train_spl=sum(e["spl"] for e in eps) / len(eps),
            )
        row.update(extra or {})
        row["decisions_per_s"] = self.decisions_this_session() / max(self._elapsed(), 1e-9)
        self.logger.log(row)
        self.stats_window = []

    def periodic(self) -> None:
        d = self.counters["decisions"]
        if d >= self.next_eval:
            self.validate()
            self.next_eval += self.cfg.eval_every
        if d >= self.next_ckpt:
            self.save("last.pt")
            self.next_ckpt = d + self.cfg.checkpoint_every

    def validate(self) -> dict:
        s = evaluate_policy(self.s.method, self.s.model, self.s.val_episodes)
        vals = {
            "val_sr": s["sr"],
            "val_spl": s["spl"],
            "val_sr_long": s["sr_long"],
            "val_spl_long": s["spl_long"],
        }
        self.history.append(
            {"decisions": self.counters["decisions"], "wall_s": self._wall(), **vals}
        )
        self.log_row(vals)
        if s["spl"] > self.best_val:
            self.best_val = s["spl"]
            self.save("best.pt")
        if self.bar is not None:  # a val set without long trials has no L>=5 figures (None)
            long_ = " / ".join(
                "-" if v is None else f"{v:.3f}" for v in (s["sr_long"], s["spl_long"])
            )
            self.bar.write(
                f"[val @ {self.counters['decisions']}] SR {s['sr']:.3f} SPL {s['spl']:.3f} "
                f"(L>=5: {long_}); best SPL {self.best_val:.3f}"
            )
        return vals

    def done(self) -> bool:
        a = self.cfg.algo
        if self.counters["decisions"] >= a.total_decisions:
            return True
        return a.max_minutes is not None and self._elapsed() / 60 >= a.max_minutes

    def start(self) -> None:
        """Called once setup and restore succeeded: only now is ``config.json`` written (a
        failed resume leaves the old one), and the log is cut back to the restored count."""
        write_config(self.cfg)
        self.logger = RunLogger(self.out, start_decisions=int(self.counters["decisions"]))
        self.bar = tqdm(
            total=self.cfg.algo.total_decisions,
            initial=self.counters["decisions"],
            desc=self.cfg.name,
            unit="dec",
            disable=not self.cfg.progress,
            mininterval=1.0,
        )
        self.counters["wall_s_base"] = float(self.counters.get("wall_s", 0.0))
        self.start_decisions = self.counters["decisions"]
        self.t0 = time.time()

    def finish(self) -> dict:
        self.counters["train_seconds"] = self._elapsed()  # worker time, before the last validation
        self.counters["decisions_per_s"] = self.decisions_this_session() / max(
            self._elapsed(), 1e-9
        )
        self.validate()
        self.save("last.pt")
        self.bar.close()
        self.logger.close()
        summary = {
            "name": self.cfg.name,
            **self.counters,
            "best_val_spl": self.best_val,
            "history": self.history,
            "phase_seconds": dict(self.phase_seconds),
            "checkpoint": str(self.out / "best.pt"),
            "host": host_info(),  # float rounding, so the trained weights, depend on it
        }
        atomic_write_json(self.out / "summary.json", summary)
        return summary


def _trainable(model: torch.nn.Module) -> list[torch.nn.Parameter]:
    return [p for p in model.parameters() if p.requires_grad]


def prepare_model(s: TrainSetup) -> None:
    """Initial weights (``init_checkpoint``) and frozen parameters (``train_only_fusion``)."""
    cfg = s.cfg
    if cfg.init_checkpoint:
        doc = read_checkpoint(cfg.init_checkpoint)
        missing, unexpected = s.model.load_state_dict(doc["model"], strict=False)
        bad = [k for k in missing if not k.startswith("fusion.")] + list(unexpected)
        if bad:
            raise ValueError(
                f"{cfg.init_checkpoint}: does not fit model.affinity="
                f"{cfg.policy.affinity!r} (keys {bad[:5]})"
            )
    if cfg.train_only_fusion:
        if getattr(s.model, "fusion", None) is None or not s.model.fusion_parameters():
            raise ValueError("train_only_fusion needs model.affinity=loat (a learned fusion)")
        for name, p in s.model.named_parameters():
            p.requires_grad = name.startswith("fusion.")


def train(cfg: RunConfig) -> dict:
    """Train a policy with A3C; returns the run summary (also in summary.json). The training
    episodes' detector is ``cfg.detector`` (see :func:`setup`); ``cfg.numerics`` is pinned
    first, before any tensor arithmetic (:func:`loat_graph.numerics.use_numerics`)."""
    use_numerics(cfg.numerics)
    torch.manual_seed(cfg.seed)
    # Batch-1 models: one thread is fastest, and validation in this process must not fight
    # the workers for the cores (with 2 threads it ran 40x slower under training load).
    torch.set_num_threads(1)
    s = setup(cfg)
    prepare_model(s)
    if isinstance(cfg.algo, A2CConfig):
        return _train_synchronous(s)
    optimizer = SharedAdam(_trainable(s.model), lr=cfg.algo.lr)
    run = Run(s, optimizer)
    run.restore()
    run.start()
    backend = cfg.algo.backend
    if backend == "single":
        _train_single(s, optimizer, run)
    elif backend == "local":
        _train_local(s, optimizer, run)
    else:
        from loat_graph.a3c.ray_backend import train_ray

        train_ray(s, optimizer, run)
    return run.finish()


def sync_optimizer(model: torch.nn.Module, a: A2CConfig) -> torch.optim.Optimizer:
    """A2C/PPO's Adam over the trainable parameters (eps 1e-5, as cleanrl); fused (one kernel
    over every parameter, a third of the step's time here); ``algo.weight_decay`` > 0 makes it
    decoupled weight decay (AdamW), 0 leaves the parameters to Adam alone."""
    return torch.optim.Adam(
        _trainable(model),
        lr=a.lr,
        eps=1e-5,
        weight_decay=a.weight_decay,
        decoupled_weight_decay=True,
        fused=True,
    )


def _train_synchronous(s: TrainSetup) -> dict:
    """A2C / PPO (``loat_graph.a3c.sync``) over the method's batched environment
    (``method.make_sync_task``: the zone method's ``VecZoneEnv``, the low-level baselines'
    ``BatchGridNav``)."""
    from loat_graph.a3c.sync import NonFiniteTraining, train_sync

    make_task = getattr(s.method, "make_sync_task", None)
    if make_task is None:
        raise ValueError(
            f"algo={s.cfg.algo.name} needs a batched environment, which method="
            f"{s.cfg.method} does not have; train it with algo=a3c"
        )
    optimizer = sync_optimizer(s.model, s.cfg.algo)
    run = Run(s, optimizer)
    run.restore()
    run.start()
    sampler = EpisodeSampler(s.worlds, s.targets, seed=worker_seed(s.cfg, 0))
    try:
        train_sync(s.cfg, s.model, optimizer, functools.partial(make_task, sampler), run)
    except NonFiniteTraining as exc:
        raise TrainingStopped(
            f"{exc} at decision {run.counters['decisions']}; last good "
            f"checkpoint: {run.out / 'last.pt'}"
        ) from None
    return run.finish()


def apply_gradients(model: torch.nn.Module, optimizer: torch.optim.Optimizer, grads: list) -> None:
    """One optimizer step of ``model``'s trainable parameters with ``grads`` (in order)."""
    for p, g in zip(_trainable(model), grads, strict=True):
        p.grad = g
    optimizer.step()


def _train_single(s: TrainSetup, optimizer: SharedAdam, run: Run) -> None:
    sampler = EpisodeSampler(s.worlds, s.targets, seed=worker_seed(s.cfg, 0))
    worker = s.method.make_worker(0, s.model, sampler)
    while not run.done():
        try:
            grads, st = worker.gradients()
        except NonFiniteLoss as exc:
            raise TrainingStopped(
                f"{exc} at decision {run.counters['decisions']}; last good "
                f"checkpoint: {run.out / 'last.pt'}"
            ) from None
        apply_gradients(s.model, optimizer, grads)
        run.on_stats(st)
        run.periodic()


def _worker_process(
    rank: int,
    s: TrainSetup,
    shared: torch.nn.Module,
    optimizer: SharedAdam,
    out_q: mp.Queue,
    stop: mp.Event,
    restarts: int,
) -> None:
    die_with_parent()  # a SIGKILL of the main process ends this worker too
    torch.set_num_threads(1)
    local = copy.deepcopy(shared)
    sampler = EpisodeSampler(s.worlds, s.targets, seed=worker_seed(s.cfg, rank, restarts))
    worker = s.method.make_worker(rank, local, sampler)
    while not stop.is_set():
        local.load_state_dict(shared.state_dict())
        try:
            grads, st = worker.gradients()
        except NonFiniteLoss as exc:
            out_q.put(("nan", rank, str(exc)))
            return
        apply_gradients(shared, optimizer, grads)
        out_q.put(("stats", rank, st))


def _train_local(s: TrainSetup, optimizer: SharedAdam, run: Run) -> None:
    ctx = mp.get_context("fork")
    s.model.share_memory()
    optimizer.share_memory()
    out_q, stop = ctx.Queue(), ctx.Event()
    restarts = [0] * s.cfg.algo.workers

    def start(rank: int):
        p = ctx.Process(
            target=_worker_process,
            daemon=True,
            args=(rank, s, s.model, optimizer, out_q, stop, restarts[rank]),
        )
        p.start()
        return p

    procs = [start(r) for r in range(s.cfg.algo.workers)]
    try:
        while not run.done():
            try:
                kind, rank, payload = out_q.get(timeout=5.0)
            except queue_mod.Empty:
                kind = None
            if kind == "stats":
                run.on_stats(payload)
                run.periodic()
            elif kind == "nan":
                raise TrainingStopped(
                    f"{payload} at decision {run.counters['decisions']}; the run "
                    f"stopped; last good checkpoint: {run.out / 'last.pt'}"
                )
            for r, p in enumerate(procs):
                if not p.is_alive() and not stop.is_set():
                    msg = f"worker {r} died (exit code {p.exitcode})"
                    if restarts[r] >= s.cfg.algo.max_worker_restarts:
                        run.save("last.pt")
                        raise TrainingStopped(
                            f"{msg} {restarts[r]} times; stopped cleanly, "
                            f"checkpoint {run.out / 'last.pt'}"
                        )
                    restarts[r] += 1
                    print(
                        f"{msg}; starting a replacement ({restarts[r]}/"
                        f"{s.cfg.algo.max_worker_restarts})"
                    )
                    procs[r] = start(r)
    finally:
        stop.set()
        for p in procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
        while True:  # drain what the workers sent last
            try:
                kind, _, payload = out_q.get_nowait()
            except (queue_mod.Empty, OSError, ValueError):
                break
            if kind == "stats":
                run.on_stats(payload)


def write_config(cfg: RunConfig) -> Path:
    """``out_dir/config.json``, written atomically (``Run.start`` calls it once the run has
    started cleanly)."""
    return atomic_write_text(
        Path(cfg.out_dir) / "config.json", json.dumps(cfg.to_dict(), indent=1, default=str) + "\n"
    )
