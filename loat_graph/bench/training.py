"""Speed and size of the zone policy: training decisions/s of A2C, PPO and A3C, inference
latency per decision, parameter counts, peak memory of each run (``bench.py train|policy``);
and training actions/s of the low-level baselines (``lowlevel_a2c``, ``lowlevel_ppo``,
``lowlevel_a3c``: SAVN's policy, one action per step, on ``BatchGridNav``)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time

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
