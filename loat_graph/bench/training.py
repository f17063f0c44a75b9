"""Speed and size of the zone policy: training decisions/s with 1 and 2 workers, inference
latency per decision, parameter counts, peak memory of a 2-worker run (``bench.py train|policy``)."""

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
import json, sys
from loat_graph.a3c.config import A3CConfig, RunConfig
from loat_graph.a3c.trainer import train
cfg = RunConfig(name="bench", out_dir=sys.argv[1], val_episodes=8, eval_every=10**12,
                checkpoint_every=10**12, progress=False,
                policy=__import__("loat_graph.policy.build", fromlist=["PolicyConfig"]).PolicyConfig(
                    affinity=sys.argv[4]),
                algo=A3CConfig(backend="local", workers=int(sys.argv[2]), total_decisions=10**9,
                               max_minutes=float(sys.argv[3]) / 60))
s = train(cfg)
print("RESULT", json.dumps({k: s[k] for k in ("decisions", "train_seconds", "decisions_per_s")}))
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


def train_run(workers: int, seconds: float, affinity: str = "none") -> dict:
    """One training run in a fresh process; decisions/s exclude set-up and validation."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen([sys.executable, "-c", TRAIN_SNIPPET, tmp, str(workers),
                                 str(seconds), affinity], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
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


def bench_train(seconds: float = 40.0, workers: tuple[int, ...] = (1, 2),
                affinity: str = "none") -> dict:
    out: dict = {"train_seconds_budget": seconds, "affinity": affinity}
    for w in workers:
        r = train_run(w, seconds, affinity)
        out[f"train_decisions_per_s_{w}w"] = r["decisions_per_s"]
        out[f"train_decisions_{w}w"] = r["decisions"]
        out[f"peak_memory_mb_{w}w"] = r["peak_memory_mb"]
        print(f"{w} worker(s): {r['decisions_per_s']:.0f} decisions/s, "
              f"peak memory {r['peak_memory_mb']:.0f} MB", flush=True)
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
        print(f"{mode:5s}: {out[f'parameters_{mode}']:,} parameters, latency p50 "
              f"{out[f'latency_ms_p50_{mode}']:.2f} ms, p99 {out[f'latency_ms_p99_{mode}']:.2f} ms",
              flush=True)
    return out


