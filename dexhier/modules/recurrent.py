"""Rolling windows kept in the TensorDict, the way TorchRL's recurrent modules keep state.

A module that needs the history of something it computes itself (the depth embedding, its own
pose estimates, the planner's past actions) cannot get it from an env ``CatFrames``. Instead it
reads the window up to ``t-1`` at the root key and writes the window up to ``t`` under
``("next", key)``; ``env.step`` keeps that entry and ``step_mdp`` moves it to the root for the
next step, as with ``LSTMModule``. Add :func:`make_window_primer` to the env so the key exists
(zeros) after a reset, and TorchRL's ``InitTracker`` so ``"is_init"`` marks fresh episodes:
where it is set the stale window is replaced by copies of a reset value.

Example:
    >>> import torch
    >>> window = torch.zeros(2, 3, 4)
    >>> push_window(window, torch.ones(2, 4))[:, -1].sum().item()
    8.0
    >>> fresh = torch.tensor([[True], [False]])
    >>> reset_window(window, torch.ones(2, 4), fresh)[:, 0].sum(-1).tolist()
    [4.0, 0.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import TensorDictPrimer

from dexhier.specs import real_box

IS_INIT = "is_init"


def next_key(key: NestedKey) -> tuple[str, ...]:
    """``("next", *key)``."""
    return ("next", key) if isinstance(key, str) else ("next", *key)


def push_window(window: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
    """Drop the oldest frame of ``window [B, T, *F]`` and append ``frame [B, *F]``."""
    return torch.cat([window[:, 1:], frame.unsqueeze(1)], dim=1)


def reset_window(window: torch.Tensor, value: torch.Tensor, is_init: torch.Tensor | None) -> torch.Tensor:
    """Where ``is_init [B, 1]`` is true, fill the whole window with ``value [B, *F]``."""
    if is_init is None:
        return window
    mask = is_init.reshape(-1, *([1] * (window.ndim - 1)))
    return torch.where(mask, value.unsqueeze(1).expand_as(window), window)


def read_window(
    tensordict: TensorDictBase, key: NestedKey, reset_value: torch.Tensor, steps: int
) -> torch.Tensor:
    """The window at ``key`` ``[B, steps, *F]``, robust to a missing key or a fresh episode.

    A missing key (first call without a primer) gives ``reset_value`` repeated; rows flagged by
    ``"is_init"`` are reset the same way. A window without ``"is_init"`` beside it is refused
    (``KeyError``): its rows could not be told fresh from continuing.
    """
    window = tensordict.get(key, None)
    if window is None:
        window = reset_value.unsqueeze(1).expand(-1, steps, *reset_value.shape[1:]).clone()
        tensordict.set(key, window)
        return window
    is_init = tensordict.get(IS_INIT, None)
    if is_init is None:
        # without it a fresh episode would read the primer's zeros (or the last episode's
        # frames) as real history: e.g. the estimator's zero quaternion, a fixed point
        raise KeyError(f"{key!r} is present but 'is_init' is not: add torchrl.envs.InitTracker() to the env "
                       "(before the primers), or pass is_init with the windows")
    window = reset_window(window.to(reset_value.dtype), reset_value, is_init)
    # Store what was used, so a loss re-evaluating the module on collected data sees it.
    tensordict.set(key, window)
    return window


def _window_spec(shape: tuple[int, ...], dtype: torch.dtype):
    # float windows as Bounded boxes: one row of bounds once batched (see dexhier.specs)
    return (
        real_box(shape, dtype=dtype)
        if dtype.is_floating_point
        else Unbounded(shape=shape, dtype=dtype)
    )


class SyncFreePrimer(TensorDictPrimer):
    """``TensorDictPrimer`` with constant defaults whose reset reads nothing back to the host.

    TorchRL's primer tests ``_reset.any()`` before it writes its defaults: a host sync per
    primer per env step on CUDA, since some episode ends at nearly every step. This one always
    writes its defaults for every world; the env's reset merge (TorchRL's
    ``_update_during_reset`` or ``SyncFreeResetEnv``'s) keeps the rows outside the reset mask,
    as it does for TorchRL's primer. Arguments as ``TensorDictPrimer``, with constant (not
    callable, not random) defaults.

    Example:
        >>> from tensordict import TensorDict
        >>> p = SyncFreePrimer(Composite(h=Unbounded(shape=(2, 3))), default_value=0.0, reset_key="_reset")
        >>> td = TensorDict({"_reset": torch.tensor([[True], [False]])}, [2])
        >>> p._reset(td, td.empty())["h"].shape
        torch.Size([2, 3])
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        constant = not callable(self.default_value) and not any(callable(v) for v in self.default_value.values())
        if self.random or not constant or self.call_before_env_reset:
            raise ValueError("SyncFreePrimer takes constant defaults only (random=False, a number or a "
                             "mapping of numbers, call_before_env_reset=False)")  # fmt: skip

    def _reset_func(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        parent = self.parent
        if parent is not None and parent.batch_locked and self.primers.shape[: len(parent.shape)] != parent.batch_size:
            self.primers = self._expand_shape(self.primers)
        for key, spec in self.primers.items(True, True):
            tensordict_reset.set(key, torch.full(spec.shape, self.default_value[key], device=spec.device,
                                                 dtype=spec.dtype))  # fmt: skip
        return tensordict_reset


def make_window_primer(
    shapes: Mapping[NestedKey, Sequence[int]], *, dtypes: Mapping[NestedKey, torch.dtype] | None = None
) -> TensorDictPrimer:
    """A primer (:class:`SyncFreePrimer`) that zero-initialises each window key with its
    per-world shape."""
    dtypes = dtypes or {}
    spec = Composite(
        {
            key: _window_spec(tuple(shape), dtypes.get(key, torch.float32))
            for key, shape in shapes.items()
        }
    )
    return SyncFreePrimer(spec, expand_specs=True)

