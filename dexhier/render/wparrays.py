"""Zero-copy views of torch tensors / Warp arrays with the dtype and shape a kernel expects."""

from __future__ import annotations

import torch
import warp as wp

__all__ = ["as_warp", "warp_device"]


def warp_device(device: torch.device) -> wp.context.Device:
    """The Warp device of a torch device ("cpu" or "cuda:k")."""
    if device.type == "cpu":
        return wp.get_device("cpu")
    if device.type == "cuda":
        return wp.get_device(f"cuda:{device.index if device.index is not None else 0}")
    raise ValueError(f"unsupported device {device}; use cpu or cuda")


def as_warp(x, dtype, shape: tuple[int, ...], device, name: str) -> wp.array:
    """View ``x`` (torch tensor or Warp array) as a Warp array of ``dtype`` and outer ``shape``.

    ``dtype`` None keeps a scalar array's own dtype (integer index arrays). Never copies: a
    tensor on the wrong device or of the wrong layout raises ValueError naming ``name``.
    """
    if x is None:
        raise ValueError(f"{name} is required here (got None)")
    if isinstance(x, torch.Tensor):
        if x.device.type != ("cpu" if device.is_cpu else "cuda") or (
            device.is_cuda and x.device.index != device.ordinal
        ):
            raise ValueError(f"{name} is on {x.device}, the renderer on {device}; move it there")
        if dtype is None:
            if x.dtype not in (torch.int32, torch.int64):
                raise ValueError(f"{name} must be int32 or int64, got {x.dtype}")
            arr = wp.from_torch(x)
        else:
            if x.dtype != torch.float32:
                raise ValueError(f"{name} must be float32, got {x.dtype}")
            arr = wp.from_torch(x, dtype=dtype)
    elif isinstance(x, wp.array):
        if x.device != device:
            raise ValueError(f"{name} is on {x.device}, the renderer on {device}")
        arr = x
        if dtype is not None and arr.dtype != dtype:
            if wp.types.type_size_in_bytes(arr.dtype) != wp.types.type_size_in_bytes(dtype):
                raise ValueError(f"{name} has dtype {arr.dtype}, expected {dtype}")
            arr = arr.view(dtype)
        if dtype is None and arr.dtype not in (wp.int32, wp.int64):
            raise ValueError(f"{name} must be an int32 or int64 array, got {arr.dtype}")
    else:
        raise ValueError(f"{name} must be a torch.Tensor or wp.array, got {type(x).__name__}")
    if tuple(arr.shape) != tuple(shape):
        raise ValueError(f"{name} must have shape {shape} (+ element dims), got {tuple(arr.shape)}")
    return arr
