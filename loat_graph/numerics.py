"""Which CPU kernels torch's float arithmetic runs on, chosen per run (``numerics=``).

A seed gives the same run twice on one machine, but torch's x86 build lets two libraries pick
their kernels per CPU: MKL (matrix products) by the processor's vendor, instruction set and
cache sizes, and ATen (element-wise ops, reductions) by its instruction set (``AVX2``,
``AVX512``). Another kernel sums in another order, the rounding differs in the last bit, and a
policy-gradient run amplifies that until the trained policies differ (docs/training.md,
"Numerics: why a seed can train differently on another machine"). Two settings:

- ``native`` (default): torch's own choice on this CPU, the fastest; runs are repeatable on
  machines of one type.
- ``portable``: MKL's ``COMPATIBLE`` branch (SSE2, the one branch MKL documents as giving the same
  results on Intel and non-Intel CPUs, given a fixed thread count) and ATen's ``default``
  (non-SIMD) kernels, through ``MKL_CBWR`` and ``ATEN_CPU_CAPABILITY``. Both libraries read these
  once, at their first operation in the process, so :func:`use_numerics` must run before any
  tensor arithmetic (importing PyG is some); it checks that the pins took effect and refuses
  otherwise. ``loat-train``, ``loat-eval`` and ``scripts/study.py`` restart themselves with the
  pins in the environment (:func:`restart_pinned`). About 0.6 times the speed of ``native``
  here (docs/training.md, "Numerics"). That portable runs agree across CPUs rests on MKL's
  documentation; it was measured on one machine type only.

:func:`numerics_state` says what the process actually runs (written into every run summary
with :func:`fingerprint`, a hash of probe operations shaped like the zone policy's: two machines
whose fingerprints differ compute differently; equal ones make it likely they agree).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import sys
from functools import cache
from pathlib import Path

import numpy as np

NUMERICS = ("native", "portable")

#: The environment that pins ``portable`` numerics.
PORTABLE_ENV = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"}

# MKL's code-branch constants (mkl_cbwr.h): what ``mkl_cbwr_get(MKL_CBWR_BRANCH)`` returns.
_MKL_BRANCH_QUERY = 1
_MKL_BRANCHES = {
    1: "OFF",
    2: "AUTO",
    3: "COMPATIBLE",
    4: "SSE2",
    6: "SSSE3",
    7: "SSE4_1",
    8: "SSE4_2",
    9: "AVX",
    10: "AVX2",
    11: "AVX512_MIC",
    12: "AVX512",
    13: "AVX512_MIC_E1",
    14: "AVX512_E1",
}


@cache
def _mkl_cbwr_get():  # noqa: ANN202 - a ctypes function or None
    """MKL's branch query as torch's CPU library exports it, or None (a build without MKL)."""
    import torch

    lib = Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"
    try:
        fn = ctypes.CDLL(str(lib)).mkl_serv_cbwr_get
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
    return fn


def mkl_branch() -> str | None:
    """The code branch MKL runs in this process: ``OFF`` (its own per-CPU choice), ``AUTO``
    (per-CPU but with fixed cache sizes and reductions), ``COMPATIBLE``, ``AVX2``, ...; None
    where torch carries no MKL. Reading it fixes the branch for the process, as MKL's first
    operation would."""
    if not torch_has_mkl():
        return None
    fn = _mkl_cbwr_get()
    if fn is None:
        return None
    code = int(fn(_MKL_BRANCH_QUERY))
    return _MKL_BRANCHES.get(code, f"code {code}")


def torch_has_mkl() -> bool:
    import torch

    return bool(torch.backends.mkl.is_available())


def numerics_state() -> dict:
    """What this process's float arithmetic runs on: ATen's CPU capability and MKL's branch."""
    import torch

    return {
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkl_branch": mkl_branch(),
    }


def _check_environment(mode: str) -> None:
    if mode not in NUMERICS:
        raise ValueError(f"numerics: must be one of {', '.join(NUMERICS)}, got {mode!r}")
    if mode == "portable":
        for key, value in PORTABLE_ENV.items():
            have = os.environ.get(key)
            if have is not None and have.strip().lower() != value.lower():
                raise ValueError(
                    f"numerics: portable sets {key}={value}, but the environment has "
                    f"{key}={have}; unset it or use numerics=native"
                )


def restart_pinned(mode: str) -> None:
    """For command-line entry points, which import torch's libraries (PyG computes at import)
    before they read their settings: if ``mode`` needs pins that this process's environment
    lacks, replace the process (``os.execve``) by the same command with :data:`PORTABLE_ENV`
    set, so torch reads them from its start. Returns when nothing needs doing; nothing of the
    command may have been written before it is called. Raises as :func:`use_numerics`."""
    _check_environment(mode)
    if mode == "native" or all(os.environ.get(k) is not None for k in PORTABLE_ENV):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], {**os.environ, **PORTABLE_ENV})


def use_numerics(mode: str) -> dict:
    """Pin this process's kernels to ``mode`` (:data:`NUMERICS`) and return
    :func:`numerics_state`. ``native`` leaves the environment's choice as it is. ``portable``
    sets :data:`PORTABLE_ENV` and must come before the process's first tensor operation; forked
    workers inherit the pins. It also fixes torch's threads at 1, as training has them (MKL
    rounds reproducibly only at a fixed thread count).

    Raises:
        ValueError: an unknown mode, or an environment that already asks for other kernels
            (``MKL_CBWR=AVX2`` with ``portable``).
        RuntimeError: ``portable`` asked after torch had already chosen its kernels.
    """
    _check_environment(mode)
    if mode == "portable":
        os.environ.update(PORTABLE_ENV)
    state = numerics_state()
    if mode == "portable":
        import torch

        torch.set_num_threads(1)  # MKL's reproducible branch needs a fixed thread count
        # what each library reports once pinned (no branch where torch carries no MKL)
        wanted = {
            "cpu_capability": "DEFAULT",
            "mkl_branch": "COMPATIBLE" if torch_has_mkl() else None,
        }
        wrong = {k: state[k] for k, v in wanted.items() if state[k] != v}
        if wrong:
            raise RuntimeError(
                f"numerics: portable could not be pinned, torch already runs {wrong} (it "
                f"chooses its kernels at the process's first tensor operation): choose "
                f"numerics=portable before any, or start the process with "
                + " ".join(f"{k}={v}" for k, v in PORTABLE_ENV.items())
            )
    return state


def fingerprint() -> str:
    """A 16-hex hash of probe operations shaped like the zone policy's (matrix and
    matrix-vector products over the 384-d text embeddings and the 117-category vocabulary, a
    masked softmax, an LSTM cell's forward and backward, an Adam step), on inputs that do not
    depend on the CPU. Machines with different fingerprints round differently; equal ones make
    it likely, not certain, that a run's every operation agrees. Computed at one thread, as
    training runs."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as training runs (MKL's COMPATIBLE rounding depends on threads)
    try:
        return _probe()
    finally:
        torch.set_num_threads(threads)


def _probe() -> str:
    import torch

    rng = np.random.default_rng(0)  # numpy's generator: the same inputs on any CPU

    def tensor(*shape: int) -> torch.Tensor:
        return torch.from_numpy(rng.standard_normal(shape).astype(np.float32))

    with torch.random.fork_rng(devices=[]):  # the cell's initialisation draws from torch's RNG
        embed, vocab = tensor(256, 384), tensor(117, 384)
        wq, wk = tensor(64, 384).requires_grad_(), tensor(64, 384).requires_grad_()
        scores = (embed @ wq.T) @ (vocab @ wk.T).T / 8.0  # (256, 117)
        mask = torch.from_numpy(rng.random((256, 117)) < 0.3)
        att = torch.softmax(scores.masked_fill(~mask, -1e9), dim=-1)
        cell = torch.nn.LSTMCell(117, 64)
        with torch.no_grad():
            for p in cell.parameters():
                p.copy_(tensor(*p.shape) * 0.1)
        h, c = cell(att, (tensor(256, 64), tensor(256, 64)))
        # matrix-vector products (batch-1 decisions, the actor's per-zone score), where MKL's
        # kernels differ most between its branches
        one = (embed[:1] @ wq.T) @ (vocab @ wk.T).T  # (1, 117)
        score = h @ tensor(64, 1)  # (256, 1)
        per_zone = torch.bmm(h.view(4, 64, 64)[:, :1], tensor(4, 64, 117))  # (4, 1, 117)
        loss = (h.tanh() * c.sigmoid()).sum() + att.logsumexp(-1).mean()
        loss = loss + one.tanh().sum() + score.sigmoid().sum() + per_zone.tanh().sum()
        loss.backward()
        params = [wq, wk, *cell.parameters()]
        torch.optim.Adam(params, lr=1e-3, fused=True).step()
        digest = hashlib.sha256()
        for t in (scores, att, h, c, one, score, per_zone, loss, *params):
            digest.update(t.detach().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]
