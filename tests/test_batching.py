"""``loat_graph.batching``: the row operations on batches of policy inputs."""

from dataclasses import dataclass

import torch

from loat_graph.batching import batch_rows, split_rows


@dataclass(frozen=True)
class Batch:
    x: torch.Tensor
    y: torch.Tensor | None = None


def test_split_rows_gives_the_blocks_that_slicing_gives_with_the_same_gradients():
    """The blocks of ``split_rows`` are the consecutive row slices (the last one shorter when
    the rows do not divide), a None field stays None, and the gradients through the blocks are
    those through the slices, bit for bit."""
    x = torch.randn(7, 3, generator=torch.Generator().manual_seed(0))
    blocks = split_rows(Batch(x), 3)
    assert [b.x.shape[0] for b in blocks] == [3, 3, 1]
    assert all(b.y is None for b in blocks)
    for i, b in enumerate(blocks):
        assert torch.equal(b.x, batch_rows(Batch(x), slice(3 * i, 3 * i + 3)).x)
    w = torch.randn(7, 3, generator=torch.Generator().manual_seed(1))
    grads = []
    for cut in (
        lambda v: split_rows(Batch(v), 3),
        lambda v: [Batch(v[i : i + 3]) for i in (0, 3, 6)],
    ):
        v = x.clone().requires_grad_(True)
        loss = sum((b.x * w[3 * i : 3 * i + 3]).sin().sum() for i, b in enumerate(cut(v)))
        (g,) = torch.autograd.grad(loss, v)
        grads.append(g)
    assert torch.equal(grads[0], grads[1])
