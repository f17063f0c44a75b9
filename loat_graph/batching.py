"""Batches of policy inputs: frozen dataclasses whose fields are tensors with the batch as their
first dimension (``ZoneBatch``, ``LowLevelInput``), a field that is None staying None."""

from __future__ import annotations

from typing import Any, TypeVar

import torch

B = TypeVar("B")


def stack_batches(items: list[B]) -> B:
    """The batches concatenated along their first dimension (T batches of N -> one of T * N,
    in order: time-major for the steps of a rollout)."""
    first: Any = items[0]

    def cat(f: str) -> torch.Tensor | None:
        if getattr(first, f) is None:
            return None
        return torch.cat([getattr(b, f) for b in items])

    return type(first)(*(cat(f) for f in first.__dataclass_fields__))


def batch_rows(batch: B, idx: torch.Tensor | int | slice) -> B:
    """The rows ``idx`` (an index tensor, a row or a slice) of a batch."""
    fields = (getattr(batch, f) for f in batch.__dataclass_fields__)  # type: ignore[attr-defined]
    return type(batch)(*(None if v is None else v[idx] for v in fields))


def split_rows(batch: B, size: int) -> list[B]:
    """The batch cut into consecutive blocks of ``size`` rows (the T steps of a time-major
    stack of T * N), by ``torch.split``: views whose backward is one concatenation of the
    blocks' gradients, where slicing each block (``batch_rows``) back-propagates a zero-filled
    tensor of the whole batch per block."""
    names = batch.__dataclass_fields__  # type: ignore[attr-defined]
    parts = [getattr(batch, f) for f in names]
    n = next(v.shape[0] for v in parts if v is not None)
    blocks = [None if v is None else torch.split(v, size) for v in parts]
    return [
        type(batch)(*(None if v is None else v[i] for v in blocks)) for i in range(-(-n // size))
    ]
