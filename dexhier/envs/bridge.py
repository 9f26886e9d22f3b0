"""Zero-copy torch views of MuJoCo Warp arrays that cannot be rebound.

A captured CUDA graph holds the device pointers of every array it touches. Replacing
``d.qpos`` (or a torch tensor derived from it) with a new array would leave the graph writing
to the old memory, silently. ``WarpViews`` hands out torch views created once; attribute
assignment raises, so callers can only write *into* the views (``view.copy_(x)``,
``view[mask] = y``), which keeps every pointer valid.
"""

from __future__ import annotations

import torch
import warp as wp


class WarpViews:
    """Read-only-binding container of torch views over Warp arrays.

    Args:
        source: an object with Warp array attributes (``mujoco_warp.Data`` or ``Model``).
        names: attribute names to expose.

    Example:
        >>> import numpy as np, warp as wp
        >>> class Holder: qpos = wp.array(np.zeros((2, 3), np.float32), device="cpu")
        >>> v = WarpViews(Holder, ["qpos"])
        >>> v.qpos.add_(1.0); float(Holder.qpos.numpy().sum())
        6.0
    """

    __slots__ = ("_views",)

    def __init__(self, source, names) -> None:
        views = {}
        for name in names:
            arr = getattr(source, name)
            if not isinstance(arr, wp.array):
                raise TypeError(f"{name!r} is not a Warp array (got {type(arr).__name__})")
            views[name] = wp.to_torch(arr, requires_grad=False)
        object.__setattr__(self, "_views", views)

    def __getattr__(self, name: str) -> torch.Tensor:
        try:
            return object.__getattribute__(self, "_views")[name]
        except KeyError:
            raise AttributeError(f"no view named {name!r}") from None

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError(
            f"cannot rebind view {name!r}: a captured graph points at its memory; "
            f"write into it instead (views.{name}.copy_(...))"
        )

    def names(self) -> tuple[str, ...]:
        return tuple(object.__getattribute__(self, "_views"))
