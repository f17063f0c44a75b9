"""``algo.backend=ray``: the same worker loop as Ray actors around a parameter holder.

The driver holds the parameters and the optimizer (the same ``Run`` bookkeeping as the local
backend); each actor builds its own scenes, zone graphs and policy copy once, then repeatedly
receives the latest weights, runs one rollout and returns its gradients. Gradients are applied
asynchronously in the order they arrive, as in A3C. To train across machines, start a cluster
(``ray start --head`` on one machine, ``ray start --address=HEAD:6379`` on the others) and pass
``algo.ray_address=auto`` (or ``HEAD:6379``); each machine needs this package installed.
"""

from __future__ import annotations

import io
from contextlib import ExitStack
from typing import TYPE_CHECKING

import torch

from loat_graph.a3c.config import RunConfig
from loat_graph.a3c.user_data import UserData

if TYPE_CHECKING:
    from loat_graph.a3c.trainer import Run, TrainSetup


def _pack(state: dict) -> bytes:
    """Weights as immutable bytes: Ray may read a tensor's buffer after ``put`` returns, while
    the optimizer already updates it in place (that tore weights into NaNs)."""
    buf = io.BytesIO()
    torch.save({k: v.detach().clone() for k, v in state.items()}, buf)
    return buf.getvalue()


def _unpack(blob: bytes) -> dict:
    return torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)


class _WorkerActor:
    def __init__(self, rank: int, cfg: RunConfig, init_state: bytes, user_data: UserData) -> None:
        torch.set_num_threads(1)
        from loat_graph.a3c.trainer import prepare_model, setup
        from loat_graph.a3c.worker import worker_seed
        from loat_graph.episodes import EpisodeSampler

        # A fresh process: the driver's scenes=, graphs= and suite= choices are applied here
        # for the actor's whole life (its scenes, and the zone graphs it reads on each reset).
        self._user_data = ExitStack()
        self._user_data.enter_context(user_data.applied())
        s = setup(RunConfig(**{**cfg.__dict__, "val_episodes": 1}))
        prepare_model(s)
        s.model.load_state_dict(_unpack(init_state))
        self.model = s.model
        sampler = EpisodeSampler(s.worlds, s.targets, seed=worker_seed(cfg, rank))
        self.worker = s.method.make_worker(rank, s.model, sampler)
        self.scenes = tuple(w.scene.name for w in s.worlds)

    def scene_names(self) -> tuple[str, ...]:
        """The train scenes this actor samples from (what the driver chose, not the defaults)."""
        return self.scenes

    def step(self, state: bytes):  # noqa: ANN201 - (grads, stats)
        from loat_graph.a3c.worker import NonFiniteLoss

        self.model.load_state_dict(_unpack(state))
        try:
            return self.worker.gradients()
        except NonFiniteLoss as exc:
            return None, str(exc)


def train_ray(s: TrainSetup, optimizer: torch.optim.Optimizer, run: Run) -> None:
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            "algo.backend=ray needs the ray extra: pip install 'loat_graph[ray]'"
        ) from exc
    from loat_graph.a3c.trainer import TrainingStopped, apply_gradients

    cfg = s.cfg
    started_here = not ray.is_initialized()
    if started_here:
        if cfg.algo.ray_address:
            ray.init(address=cfg.algo.ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=cfg.algo.workers, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_restarts=cfg.algo.max_worker_restarts)(_WorkerActor)
        state = _pack(s.model.state_dict())
        user_data = UserData.current()  # scenes=, graphs=, suite=FILE: actors do not inherit them
        actors = [remote.remote(r, cfg, state, user_data) for r in range(cfg.algo.workers)]
        pending = {a.step.remote(state): a for a in actors}
        while not run.done():
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            actor = pending.pop(ref)
            grads, st = ray.get(ref)
            if grads is None:
                raise TrainingStopped(
                    f"{st} at decision {run.counters['decisions']}; the run stopped; "
                    f"last good checkpoint: {run.out / 'last.pt'}"
                )
            # Copy out of Ray's object store: the buffers go away with the reference.
            apply_gradients(s.model, optimizer, [None if g is None else g.clone() for g in grads])
            del ref, ready
            run.on_stats(st)
            run.periodic()
            pending[actor.step.remote(_pack(s.model.state_dict()))] = actor
        for ref in pending:
            ray.cancel(ref)
    finally:
        if started_here:
            ray.shutdown()
