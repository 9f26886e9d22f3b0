"""Reading fixed-length windows out of history tensors ``[B, T, D]``.

Histories come from TorchRL's ``CatFrames`` (or the modules' own recurrent state) and are
ordered oldest first, current step last. Modules ask for exactly ``steps`` frames; to be robust
to how a pipeline was configured, :func:`last_steps` accepts longer histories (keeps the most
recent ``steps``), shorter ones (left-pads by repeating the oldest frame, as ``CatFrames``
does after a reset) and a bare current frame ``[B, D]`` (treated as ``T = 1``).

Example:
    >>> import torch
    >>> last_steps(torch.arange(10.0).reshape(1, 5, 2), 3).shape
    torch.Size([1, 3, 2])
    >>> last_steps(torch.zeros(4, 16), 3).shape  # a single frame is repeated
    torch.Size([4, 3, 16])
"""

from __future__ import annotations

import torch


def last_steps(
    history: torch.Tensor, steps: int, *, feature_ndim: int = 1, batch_ndim: int = 1
) -> torch.Tensor:
    """Return ``[B, steps, *feature]`` from ``[B, T, *feature]`` or ``[B, *feature]``.

    Args:
        history: the history tensor, time dimension at ``-(feature_ndim + 1)``, or a single
            frame without a time dimension.
        steps: how many of the most recent frames to keep.
        feature_ndim: number of trailing feature dimensions (0 for integer actions ``[B, T]``).
        batch_ndim: batch dimensions (1 for ``[B]``, 2 for collected ``[B, T_rollout]`` data);
            a tensor with fewer than ``batch_ndim + 1 + feature_ndim`` dims is a single frame.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if history.ndim < batch_ndim + 1 + feature_ndim:  # no time dimension: one frame
        history = history.unsqueeze(history.ndim - feature_ndim)
    time_dim = history.ndim - feature_ndim - 1
    length = history.shape[time_dim]
    if length >= steps:
        return history.narrow(time_dim, length - steps, steps)
    oldest = history.narrow(time_dim, 0, 1)
    pad_shape = [-1] * history.ndim
    pad_shape[time_dim] = steps - length
    return torch.cat([oldest.expand(*pad_shape), history], dim=time_dim)


def flat_last_steps(history: torch.Tensor, steps: int) -> torch.Tensor:
    """:func:`last_steps` flattened to ``[B, steps * D]`` (oldest frame first)."""
    return last_steps(history, steps).flatten(-2)
