"""The machine a figure was measured on, recorded next to it (run summaries, the study's
results.json, the benchmark scripts' JSON).

Training is deterministic given the seed on one machine, but float rounding depends on the CPU
kernels torch dispatches to (ATen's CPU capability, e.g. AVX2 or AVX512, and MKL's code branch)
and on the number of threads, so two machines can train the same seed to different policies
(docs/training.md, "Numerics: why a seed can train differently on another machine"). These
fields say which machine, and which kernels (:mod:`loat_graph.numerics`), a number came from.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), else ``platform.processor()``, else
    ``"unknown"``."""
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def host_info() -> dict:
    """Python and torch versions, the CPU (model, count, the kernels torch uses: ATen's
    capability, MKL's branch and the :func:`~loat_graph.numerics.fingerprint` of their
    rounding) and torch's intra-op threads: plain JSON values."""
    import torch

    from loat_graph.numerics import fingerprint, mkl_branch

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "cpu_model": cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkl_branch": mkl_branch(),
        "numerics_fingerprint": fingerprint(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
    }
