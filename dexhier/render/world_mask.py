"""The check every per-world ``mask`` / ``worlds`` argument of the renderer goes through.

A mask of another shape would broadcast (a length-1 mask resets or noises every world), so
anything but a bool tensor of shape ``[N]`` is refused.
"""

from __future__ import annotations

import torch


def check_world_mask(mask: torch.Tensor, num_worlds: int, *, name: str = "mask") -> torch.Tensor:
    """``mask`` itself when it is a bool tensor of shape ``[num_worlds]``; else a ``ValueError``.

    Example:
        >>> check_world_mask(torch.tensor([True, False]), 2).tolist()
        [True, False]
    """
    if not isinstance(mask, torch.Tensor) or mask.dtype != torch.bool or tuple(mask.shape) != (num_worlds,):
        got = f"{mask.dtype} {tuple(mask.shape)}" if isinstance(mask, torch.Tensor) else type(mask).__name__
        raise ValueError(f"{name} must be a bool tensor of shape ({num_worlds},), one entry per world; got {got}")
    return mask
