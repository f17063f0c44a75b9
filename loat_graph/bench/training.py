"""Speed and size of the zone policy: training decisions/s of A2C, PPO and A3C, inference
latency per decision, parameter counts, peak memory of each run (``bench.py train|policy``);
and training actions/s of the low-level baselines (``lowlevel_a2c``, ``lowlevel_ppo``,
``lowlevel_a3c``: SAVN's policy, one action per step, on ``BatchGridNav``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import torch

TRAIN_SNIPPET = """
import dataclasses, json, sys
from loat_graph.a3c.config import ALGOS, RunConfig
from loat_graph.a3c.trainer import train
from loat_graph.policy.build import PolicyConfig
out, algo, workers, seconds, affinity, n_envs, method, rollout, settings, overrides = sys.argv[1:11]
extra = {} if algo == "a3c" else {"envs_per_worker": int(n_envs)}
extra.update(json.loads(settings))
if int(rollout):
    extra["rollout"] = int(rollout)
run = dict(name="bench", out_dir=out, suite="study", val_suites=("small",), val_episodes=8,
           eval_every=10**12, checkpoint_every=10**12, progress=False)
budget = dict(backend="local", workers=int(workers), total_decisions=10**9,
              max_minutes=float(seconds) / 60, **extra)
overrides = json.loads(overrides)
if overrides:  # loat-train's own composition: experiment=hoz and the given overrides
    from hydra import compose, initialize_config_module
    from loat_graph.cli.train import run_config
    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        base = ["experiment=hoz", f"algo={algo}", f"model.affinity={affinity}",
                f"out_dir={out}", "name=bench"]
        rc = run_config(compose("train", overrides=base + overrides))
    cfg = dataclasses.replace(rc, **run, algo=dataclasses.replace(rc.algo, **budget))
else:
    cfg = RunConfig(**run, method=method, policy=PolicyConfig(affinity=affinity),
                    algo=ALGOS[algo](**budget))
s = train(cfg)
res = {k: s[k] for k in ("decisions", "train_seconds", "decisions_per_s", "phase_seconds")}
run = dataclasses.asdict(cfg)
print("RESULT", json.dumps({**res, "algo": run["algo"], "run": run}, default=str))
"""


def _tree_pss(pid: int) -> float:
    """Proportional set size of a process and its children in bytes (shared pages counted once)."""
    import psutil

    total = 0.0
    try:
        proc = psutil.Process(pid)
        for p in [proc, *proc.children(recursive=True)]:
            try:
                total += p.memory_full_info().pss
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                pass
    except psutil.NoSuchProcess:
        pass
    return total


#: Prefix of the low-level baselines' entries in ``algos`` (``lowlevel_a2c``: SAVN with A2C).
LOWLEVEL = "lowlevel_"
#: Actions per update and episode of the low-level runs (``conf/experiment/savn.yaml``).
LOWLEVEL_ROLLOUT = 20


#: One process of ``bench.py learner``. It uses only APIs that older checkouts have too (it runs
#: against ``--compare``'s package), so it composes the run itself rather than calling a helper.
LEARNER_SNIPPET = """
import dataclasses, functools, json, sys, time
import torch
from hydra import compose, initialize_config_module
from loat_graph.a3c import trainer as tr
from loat_graph.a3c.sync import SyncTrainer
from loat_graph.cli.train import run_config
from loat_graph.episodes import EpisodeSampler
torch.set_num_threads(1)
out, algo, n_envs, rollouts, overrides = sys.argv[1:6]
with initialize_config_module("loat_graph.conf", version_base="1.3"):
    base = ["experiment=hoz", f"algo={algo}", f"out_dir={out}", "name=bench"]
    rc = run_config(compose("train", overrides=base + json.loads(overrides)))
cfg = dataclasses.replace(rc, suite="study", val_suites=("small",), val_episodes=8, progress=False,
    algo=dataclasses.replace(rc.algo, backend="local", workers=1, envs_per_worker=int(n_envs)))
s = tr.setup(cfg)
sampler = EpisodeSampler(s.worlds, s.targets, seed=0)
t = SyncTrainer(cfg, s.model, tr.sync_optimizer(s.model, cfg.algo),
                functools.partial(s.method.make_sync_task, sampler))
for _ in range(3):  # warm-up
    t.update(t.rollout())
t.seconds = dict.fromkeys(t.seconds, 0.0)
d0 = t.decisions
for _ in range(int(rollouts)):
    t.update(t.rollout())
n = t.decisions - d0
import loat_graph
us = {k: v / n * 1e6 for k, v in t.seconds.items() if k != "sync"}
print("RESULT", json.dumps({"package": loat_graph.__file__, "us": us}))
"""


def train_run(
    algo: str,
    workers: int,
    seconds: float,
    affinity: str = "none",
    n_envs: int = 256,
    method: str = "zone",
    rollout: int = 0,
    settings: dict | None = None,
    overrides: list[str] | None = None,
) -> dict:
    """One training run in a fresh process; decisions/s exclude set-up and validation.
    ``rollout``: steps per update (0: the algorithm's default); ``settings``: more fields of
    the algorithm's config (e.g. ``{"epochs": 2}`` for PPO); ``overrides``: ``loat-train``
    overrides (``zones.n_zones=16``), composed as ``loat-train experiment=hoz algo=ALGO``
    composes them (without any, the run is ``RunConfig``'s defaults and ``method``). The
    result holds the run's whole config under ``run``."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                TRAIN_SNIPPET,
                tmp,
                algo,
                str(workers),
                str(seconds),
                affinity,
                str(n_envs),
                method,
                str(rollout),
                json.dumps(settings or {}),
                json.dumps(list(overrides or [])),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        peak = [0.0]

        def watch() -> None:
            while proc.poll() is None:
                peak[0] = max(peak[0], _tree_pss(proc.pid))
                time.sleep(0.5)

        t = threading.Thread(target=watch, daemon=True)
        t.start()
        out, _ = proc.communicate()
        t.join()
    line = [x for x in out.splitlines() if x.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"training benchmark run failed (exit {proc.returncode}): {out[-2000:]}")
    res = json.loads(line[0].removeprefix("RESULT "))
    res["peak_memory_mb"] = peak[0] / 2**20
    return res


def bench_train(
    seconds: float = 40.0,
    algos: tuple[str, ...] = ("a2c", "ppo", "a3c"),
    workers: int = 2,
    affinity: str = "none",
    n_envs: int = 256,
    lowlevel_envs: int = 128,
    ppo_epochs: int | None = None,
    overrides: tuple[str, ...] = (),
) -> dict:
    """Training decisions/s of each algorithm with ``workers`` processes (A2C/PPO: ``n_envs``
    episodes each). ``decisions_per_s`` is the first zone algorithm's (the default, A2C).
    ``lowlevel_<algo>`` entries train SAVN's low-level policy instead (``lowlevel_envs``
    episodes per worker, rollouts of ``LOWLEVEL_ROLLOUT`` actions): ``actions_per_s_<entry>``.
    ``ppo_epochs``: PPO's passes over each rollout (None: ``PPOConfig``'s default).
    ``overrides``: ``loat-train`` overrides of the zone runs (e.g. the study's zone settings,
    ``loat_graph.study.methods.ZONE_SETTINGS``; :func:`train_run`)."""
    from loat_graph.a3c.config import PPOConfig

    out: dict = {
        "train_seconds_budget": seconds,
        "affinity": affinity,
        "workers": workers,
        "envs_per_worker": n_envs,
        "ppo_epochs": PPOConfig.epochs if ppo_epochs is None else ppo_epochs,
        "overrides": list(overrides),
    }
    for algo in algos:
        if algo.startswith(LOWLEVEL):  # the low-level baselines: one decision is one action
            out["lowlevel_envs_per_worker"] = lowlevel_envs
            args = (algo.removeprefix(LOWLEVEL), workers, seconds, "none", lowlevel_envs)
            r = train_run(*args, "lowlevel", LOWLEVEL_ROLLOUT)
            unit, budget, label = "actions", 5e6, "5m_actions"
        else:
            settings = {"epochs": ppo_epochs} if algo == "ppo" and ppo_epochs else None
            r = train_run(
                algo, workers, seconds, affinity, n_envs, settings=settings, overrides=overrides
            )
            if algo == "ppo":  # the run's own, --ppo-epochs or an algo.epochs override
                out["ppo_epochs"] = r["algo"]["epochs"]
            if overrides:  # what the overrides made of the run
                run = r["run"]
                out["zone_settings"] = {
                    "n_zones": run["graph"]["n_zones"],
                    "target_prior": run["target_prior"],
                    "walk_goal": run["walk_goal"],
                }
            unit, budget, label = "decisions", 2e6, "2m_decisions"
        phases = r.get("phase_seconds") or {}  # A2C / PPO: where rank 0's time went
        if phases:
            out[f"phase_seconds_{algo}"] = phases
        out[f"{unit}_per_s_{algo}"] = r["decisions_per_s"]
        out[f"{unit}_{algo}"] = r["decisions"]
        out[f"peak_memory_mb_{algo}"] = r["peak_memory_mb"]
        out[f"minutes_for_{label}_{algo}"] = budget / r["decisions_per_s"] / 60
        print(
            f"{algo}: {r['decisions_per_s']:.0f} {unit}/s with {workers} worker(s), peak "
            f"memory {r['peak_memory_mb']:.0f} MB",
            flush=True,
        )
        if phases:
            total = max(sum(phases.values()), 1e-9)
            shares = ", ".join(f"{k} {v / total:.0%}" for k, v in phases.items())
            print(f"  rank 0's time by phase: {shares} (phase_seconds_{algo})", flush=True)
    zone = [a for a in algos if not a.startswith(LOWLEVEL)]
    if zone:
        out["decisions_per_s"] = out[f"decisions_per_s_{zone[0]}"]
    return out


def bench_policy(n_obs: int = 300, repeats: int = 3) -> dict:
    """Latency of one greedy decision (batch 1, one CPU thread) on real zone observations."""
    from loat_graph.episodes import load_episodes, suite_episode_file
    from loat_graph.policy.build import PolicyConfig, build_policy
    from loat_graph.policy.graphs import SceneGraphs
    from loat_graph.policy.inputs import zone_batch
    from loat_graph.policy.zone_env import ZoneNavEnv
    from loat_graph.sim.env import GridNavEnv
    from loat_graph.sim.world import load_world

    torch.set_num_threads(1)
    graphs = SceneGraphs()
    batches = []
    rng = np.random.default_rng(0)
    for ep in load_episodes(suite_episode_file("small", "val")):
        if len(batches) >= n_obs:
            break
        env = GridNavEnv(load_world(ep.scene), ep.target, ep.start)
        env.reset()
        graph, prior = graphs.get(ep.scene)
        zenv = ZoneNavEnv(graph, prior)
        obs = zenv.reset(env)
        while obs is not None and len(batches) < n_obs:
            batches.append(zone_batch(obs, graph))
            obs, _ = zenv.step(int(rng.choice(np.flatnonzero(obs.valid))))
    out: dict = {"policy_observations": len(batches)}
    for mode in ("none", "ea", "ga", "loat"):
        model = build_policy(PolicyConfig(affinity=mode)).eval()
        out[f"parameters_{mode}"] = sum(p.numel() for p in model.parameters())
        times = []
        with torch.no_grad():
            for b in batches[:20]:  # warm-up
                model.act(b, model.initial_hidden(1), deterministic=True)
            for _ in range(repeats):
                for b in batches:
                    h = model.initial_hidden(1)
                    t0 = time.perf_counter()
                    model.act(b, h, deterministic=True)
                    times.append(time.perf_counter() - t0)
        ms = np.array(times) * 1e3
        out[f"latency_ms_p50_{mode}"] = float(np.percentile(ms, 50))
        out[f"latency_ms_p99_{mode}"] = float(np.percentile(ms, 99))
        print(
            f"{mode:5s}: {out[f'parameters_{mode}']:,} parameters, latency p50 "
            f"{out[f'latency_ms_p50_{mode}']:.2f} ms, p99 {out[f'latency_ms_p99_{mode}']:.2f} ms",
            flush=True,
        )
    return out


def learner_run(algo: str, n_envs: int, rollouts: int, overrides: list[str], tree: str) -> dict:
    """One process of :func:`bench_learner` with ``tree`` first on its path (its package is
    timed): microseconds per decision of each phase (``env``, ``policy``, ``update``)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([tree, os.environ.get("PYTHONPATH", "")])}
    with tempfile.TemporaryDirectory() as tmp:
        args = [tmp, algo, str(n_envs), str(rollouts), json.dumps(list(overrides))]
        proc = subprocess.run(
            [sys.executable, "-c", LEARNER_SNIPPET, *args],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp,
        )
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"learner benchmark in {tree} failed: {proc.stderr[-2000:]}")
    res = json.loads(line[0].removeprefix("RESULT "))
    package = Path(res["package"]).resolve()
    if not package.is_relative_to(Path(tree).resolve()):  # an installed copy came first
        raise RuntimeError(f"learner benchmark of {tree} imported {package} instead")
    return res["us"]


def bench_learner(
    algos: tuple[str, ...] = ("a2c", "ppo"),
    n_envs: int = 128,
    rollouts: int = 20,
    rounds: int = 3,
    overrides: tuple[str, ...] = (),
    compare: str | None = None,
    ppo_epochs: int | None = None,
) -> dict:
    """The learner without the machine's other rank: one process, one thread, N = ``n_envs``
    episodes, ``rollouts`` rollouts and updates after 3 of warm-up, timed by the trainer's own
    phase clocks, in microseconds per decision (``us_per_decision_<phase>_<algo>``, the median
    of ``rounds`` fresh processes). ``overrides``: ``loat-train`` overrides on ``experiment=hoz
    algo=ALGO``. ``compare``: the root of another checkout, timed in the same way in
    alternation with this one (``compare_us_per_decision_...``), so two versions of the code
    meet the machine's drifting speed alike. ``ppo_epochs``: PPO's passes over each rollout
    (None: ``PPOConfig``'s default; the study's: 2)."""
    trees = {"": str(Path(__file__).resolve().parents[2])}
    out: dict = {
        "envs": n_envs,
        "rollouts": rollouts,
        "rounds": rounds,
        "overrides": list(overrides),
        "ppo_epochs": ppo_epochs,
    }
    if compare is not None:
        if not (Path(compare) / "loat_graph" / "__init__.py").is_file():
            raise ValueError(f"bench learner: --compare {compare} is not a loat_graph checkout")
        trees["compare_"] = out["compare_tree"] = str(Path(compare).resolve())
    for algo in algos:
        runs: dict[str, list[dict]] = {k: [] for k in trees}
        sets = list(overrides)
        if algo == "ppo" and ppo_epochs:
            sets.append(f"algo.epochs={ppo_epochs}")
        for _ in range(rounds):
            for key, tree in trees.items():
                runs[key].append(learner_run(algo, n_envs, rollouts, sets, tree))
        for key, rs in runs.items():
            for phase in rs[0]:
                us = [r[phase] for r in rs]
                out[f"{key}us_per_decision_{phase}_{algo}"] = float(np.median(us))
                out[f"{key}us_per_decision_{phase}_{algo}_runs"] = us
        for key in trees:
            line = ", ".join(
                f"{p} {out[f'{key}us_per_decision_{p}_{algo}']:.1f}" for p in runs[key][0]
            )
            print(f"{algo} {trees[key]}: us per decision, median of {rounds}: {line}", flush=True)
    return out


def bench_walk_tables(
    walk_goal: str = "near", n_zones: int = 16, scenes: int | None = None
) -> dict:
    """Time and size of the batched trainer's walk tables (``ZoneTables``, as
    ``ZoneMethod.prepare`` builds them for the ``study`` suite's training rooms, their targets
    and the trainer's 1000 val episodes) under ``walk_goal``: built from an empty cache folder,
    then read back from it, each in a fresh process (a cold and a warm start). ``scenes``: the
    first N training rooms only (a quick look)."""
    snippet = """
import json, resource, sys, time
from loat_graph.a3c.config import PPOConfig, RunConfig
from loat_graph.a3c.trainer import validation_episodes
from loat_graph.a3c.zone_method import ZoneMethod
from loat_graph.graph import ZoneSettings
from loat_graph.policy.vec_zone_env import cell_distances
from loat_graph.scenes import load_scenes
from loat_graph.sim.world import load_world
walk_goal, n_zones, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cfg = RunConfig(suite="study", val_suites=("hoz22", "small"), val_episodes=1000,
                graph=ZoneSettings(n_zones=n_zones), target_prior="pose_model",
                walk_goal=walk_goal, algo=PPOConfig())
scenes = load_scenes(split="train")
worlds = [load_world(s.name) for s in (scenes[:n] if n else scenes)]
val = validation_episodes(cfg)
if n:  # a quick look: the val episodes of the first n val rooms
    keep = sorted({e.scene for e in val})[:n]
    val = [e for e in val if e.scene in keep]
method = ZoneMethod(cfg)
# what every walk goal needs (zone graphs, priors, pose belief, cell distances) is built first
for w in [*worlds, *(load_world(s) for s in sorted({e.scene for e in val}))]:
    method.graphs.get(w.scene.name)
    cell_distances(w)
t = time.perf_counter()
method.prepare(worlds, val)
seconds = time.perf_counter() - t
tb = method.tables
rows = int((tb.goal_rows[:, :, 0] >= 0).sum()) if tb.goal_rows is not None else 0
flat = getattr(tb, "goal_flat", None)
moves = getattr(tb, "goal_move", None)
# a walk in two legs (near_best) also holds each leg's distances and the second leg's moves
legs = {id(a): a for leg in getattr(tb, "goal_legs", []) for a in leg}
legs = [a for a in legs.values() if a is not flat and a is not moves]
print(json.dumps({"seconds": seconds, "rows": rows, "scenes": len(tb.names),
                  "goal_flat_mb": 0.0 if flat is None else flat.nbytes / 2**20,
                  "goal_move_mb": 0.0 if moves is None else moves.nbytes / 2**20,
                  "goal_legs_mb": sum(a.nbytes for a in legs) / 2**20,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""
    out: dict = {"walk_goal": walk_goal, "n_zones": n_zones}
    with tempfile.TemporaryDirectory() as cache:  # the cold start's empty cache folder
        env = {**os.environ, "LOAT_GRAPH_CACHE": cache}
        for start in ("cold", "warm"):
            res = subprocess.run(
                [sys.executable, "-c", snippet, walk_goal, str(n_zones), str(scenes or 0)],
                env=env,
                capture_output=True,
                text=True,
                check=False,
            )
            if res.returncode:
                raise RuntimeError(f"walk-table bench ({start}) failed:\n{res.stderr[-2000:]}")
            fig = json.loads(res.stdout.strip().splitlines()[-1])
            out[f"{start}_build_s"] = fig.pop("seconds")
            out[f"{start}_peak_rss_mb"] = fig.pop("peak_rss_mb")
            out.update(fig)
    if out["rows"]:
        out["cold_s_per_table"] = out["cold_build_s"] / out["rows"]
    return out
