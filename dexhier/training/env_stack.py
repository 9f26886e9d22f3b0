"""The TorchRL transform stack every stage puts on the in-hand env (one place, one order).

Order: joint scaling (``JointScaling``, a sync-free ``ObservationNorm``: joint positions and
PD targets mapped to [-1, 1] by the joint limits, as HORA feeds them) → ``CatFrames`` histories
(``MaskedResetCatFrames``: partial resets without host syncs) → ``InitTracker`` →
``StepCounter`` → ``RewardSum`` → optional blank depth → optional estimate-divergence reset →
the modules' primers (recurrent windows, ``SyncFreePrimer``). On CUDA the stack's auto-reset
reads nothing back to the host (``SyncFreeResetEnv``). The env's reset inputs (its
``state_spec`` keys, e.g. the rotation env's ``commanded_axis_id``) stay in the stack's
``state_spec``, which is what TorchRL's ``TransformedEnv`` forwards to the env at reset.

Keys added (batch ``[N]``): ``("history", "joint_pos")`` / ``("history", "joint_target")``
[N, joint_history, 16]; with ``object_history`` > 0 also ``("history", "object_pos_obs")`` [N,
K, 3] and ``("history", "object_quat_obs")`` [N, K, 4]; ``"is_init"``, ``"step_count"``,
``"episode_reward"``; ``"depth"`` [N, 1, H, W] zeros when ``blank_depth`` is set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torchrl.envs import (
    CatFrames,
    Compose,
    InitTracker,
    ObservationNorm,
    RewardSum,
    StepCounter,
    Transform,
    UnsqueezeTransform,
)

from dexhier import keys
from dexhier.envs.auto_reset import SyncFreeResetEnv
from dexhier.modules.recurrent import SyncFreePrimer
from dexhier.specs import real_box


@dataclass
class EnvStackConfig:
    """What the stack adds.

    Args:
        joint_history: CatFrames length of joint positions/targets (teacher 3, student 30).
        object_history: CatFrames length of the noisy object pose (planner 6; 0 = none).
        scale_joints: map joint positions and targets to [-1, 1] by the joint limits.
        blank_depth: (H, W) of all-zero depth frames to add when the env renders none.
    """

    joint_history: int = 3
    object_history: int = 0
    scale_joints: bool = True
    blank_depth: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.joint_history < 1 or self.object_history < 0:
            raise ValueError(f"joint_history must be >= 1 and object_history >= 0, got "
                             f"{self.joint_history}, {self.object_history}")


class JointScaling(ObservationNorm):
    """``ObservationNorm`` in its standard-normal form, ``(obs - loc) / scale``, that never reads
    a tensor back to the host.

    TorchRL's transform keeps ``standard_normal`` as a buffer and tests it with ``if`` on every
    call; on CUDA that is one host sync per key per env step. The stack only uses the
    standard-normal form, so the test goes. Arguments and state dict as ``ObservationNorm``
    (``standard_normal`` must be ``True``); ``in_keys`` are scaled in place, any shape.

    Example:
        >>> lo, hi = torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 2.0])
        >>> t = JointScaling(loc=(hi + lo) / 2, scale=(hi - lo) / 2, in_keys=["q"], standard_normal=True)
        >>> from tensordict import TensorDict
        >>> t(TensorDict({"q": torch.stack([lo, hi])}, [2]))["q"]
        tensor([[-1., -1.],
                [ 1.,  1.]])
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not bool(self.standard_normal):  # a CPU buffer here: read once, at construction
            raise ValueError("JointScaling is the standard-normal form: pass standard_normal=True")

    def _apply_transform(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.loc) / self.scale


class MaskedResetCatFrames(CatFrames):
    """``CatFrames`` (``padding="same"``, a negative ``dim``) whose partial reset is one masked
    ``torch.where`` and reads no tensor back to the host.

    TorchRL's transform refills the reset rows through boolean-mask indexing (``_reset.all()``,
    ``buffer[_reset]``, ...): six host syncs per key per env step, since at 16,384 worlds some
    episode ends at nearly every step (``benchmarks/sync_audit.py`` counts them). Stepping is
    TorchRL's. Arguments as ``CatFrames``;
    each ``in_key`` [B, 1, D] gives its ``out_key`` window [B, N, D] (``dim=-2``).

    Example:
        >>> from tensordict import TensorDict
        >>> t = MaskedResetCatFrames(N=3, dim=-2, in_keys=["x"], out_keys=["h"])
        >>> frame = lambda a, b: TensorDict({"x": torch.tensor([[[a]], [[b]]])}, [2])
        >>> _ = t._call(frame(1.0, 2.0), _reset=torch.tensor([True, True]))  # episodes start
        >>> _ = t._call(frame(11.0, 12.0))  # a step shifts every window
        >>> t._call(frame(11.0, 30.0), _reset=torch.tensor([False, True]))["h"].squeeze(-1)
        tensor([[ 1.,  1., 11.],
                [30., 30., 30.]])
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.padding != "same" or self.dim >= 0:
            raise ValueError(f"MaskedResetCatFrames needs padding='same' and dim < 0, got "
                             f"{self.padding!r}, {self.dim}")  # fmt: skip

    def _call(self, next_tensordict, _reset=None):
        if _reset is None:
            return super()._call(next_tensordict)
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            name = f"_cat_buffers_{in_key}"
            data, buffer = next_tensordict.get(in_key), getattr(self, name)
            if isinstance(buffer, torch.nn.parameter.UninitializedBuffer):
                buffer = self._make_missing_buffer(data, name)
            repeats = [1] * buffer.ndim
            repeats[self.dim] = self.N
            mask = _reset.reshape(*_reset.shape, *([1] * (buffer.ndim - _reset.ndim)))
            # a reset row's window is its first frame repeated (TorchRL's "same" padding)
            buffer.copy_(torch.where(mask, data.repeat(repeats), buffer))
            next_tensordict.set(out_key, buffer.clone())
        return next_tensordict


def _blank_depth(env, hw: tuple[int, int]) -> SyncFreePrimer:
    # A primer sets the key at reset and carries it over at every step: constant zeros.
    spec = real_box((1, *hw), device=env.device, low=0.0)
    return SyncFreePrimer({keys.DEPTH: spec}, default_value=0.0, expand_specs=True)


def _history(in_keys: list, steps: int) -> list[Transform]:
    # CatFrames concatenates along an existing dim: give each frame a time dim of 1 first.
    out_keys = [keys.history_key(k) for k in in_keys]
    return [UnsqueezeTransform(dim=-2, in_keys=in_keys, out_keys=out_keys),
            MaskedResetCatFrames(N=steps, dim=-2, in_keys=out_keys, out_keys=out_keys)]


def make_env_stack(env, config: EnvStackConfig, *, extra: Sequence[Transform] = ()) -> SyncFreeResetEnv:
    """Wrap ``env`` (an ``InHandEnv``) in the stack; ``extra`` transforms (primers, …) go last.
    The result auto-resets without host reads on CUDA (:class:`SyncFreeResetEnv`)."""
    joints = [keys.JOINT_POS, keys.JOINT_TARGET]
    transforms: list[Transform] = []
    if config.scale_joints:
        lo, hi = env.joint_lo, env.joint_hi
        transforms.append(JointScaling(loc=(hi + lo) / 2, scale=(hi - lo) / 2, in_keys=joints,
                                       standard_normal=True))
    transforms += _history(joints, config.joint_history)
    if config.object_history:
        transforms += _history([keys.OBJECT_POS_OBS, keys.OBJECT_QUAT_OBS], config.object_history)
    transforms += [InitTracker(), StepCounter(), RewardSum()]
    if config.blank_depth is not None:
        transforms.append(_blank_depth(env, tuple(config.blank_depth)))
    transforms += list(extra)
    stack = SyncFreeResetEnv(env, Compose(*transforms))
    dropped = set(env.state_spec.keys(True, True)) - set(stack.state_spec.keys(True, True))
    if dropped:  # TransformedEnv._reset forwards only the stack's state keys to the env
        raise ValueError(f"a transform of the stack drops the env's reset inputs {sorted(map(str, dropped))} from "
                         "state_spec, so reset could not pass them to the env; keep them in its transform_state_spec")
    return stack


def zero_like_depth(num_worlds: int, hw: tuple[int, int], device: torch.device | str) -> torch.Tensor:
    """A blank ``[N, 1, H, W]`` depth batch (tests, examples)."""
    return torch.zeros(num_worlds, 1, *hw, device=device)
