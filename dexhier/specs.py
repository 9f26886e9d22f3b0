"""Observation specs that stay small at 16,384 worlds.

TorchRL's ``Unbounded`` spec keeps full-size ``low``/``high`` tensors (``[*batch, *shape]``, on
the spec's device), and every transform of a ``TransformedEnv`` ends up holding its own copy of
the specs (the parent envs it builds for its predecessors). For the planner env with depth at
16,384 worlds that was ~27 copies of a 268 MB depth box alone, on the GPU: the out-of-memory
error of the first planner benchmark. A ``Bounded`` spec placed in a batched ``Composite``
keeps a single row of its bounds (TorchRL registers the batch size and de-duplicates), so every
float observation here is a ``Bounded`` box, infinite where no physical bound applies.

``zero()`` and ``is_in`` work as usual; ``rand()`` of an infinite box is not finite (there is
no uniform distribution on the real line), so draw random observations from a finite one.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchrl.data import Bounded


def real_box(
    shape: Sequence[int],
    *,
    device: torch.device | str | None = None,
    low: float = -float("inf"),
    high: float = float("inf"),
    dtype: torch.dtype = torch.float32,
) -> Bounded:
    """A float observation spec of ``shape`` (batch dims first) with bounds ``[low, high]``.

    Args:
        shape: the full spec shape, batch dimensions included.
        device: the spec's device.
        low, high: the bounds (default: the whole real line).
        dtype: a floating dtype.

    Example:
        >>> from torchrl.data import Composite
        >>> spec = Composite(depth=real_box((4096, 1, 64, 64), low=0.0), shape=(4096,))
        >>> spec["depth"].space._low.shape  # one row of bounds, not 4096
        torch.Size([1, 64, 64])
    """
    if not dtype.is_floating_point:
        raise TypeError(f"real_box is for floating observations, got dtype={dtype}")
    if not low < high:
        raise ValueError(f"real_box needs low < high, got low={low}, high={high}")
    return Bounded(low, high, shape=tuple(shape), device=device, dtype=dtype)
