"""TorchRL's auto-reset (``step_and_maybe_reset``) without host reads: ``SyncFreeAutoReset``
(a mixin of the in-hand envs) and ``SyncFreeResetEnv`` (the stages' ``TransformedEnv``).

TorchRL's ``maybe_reset`` asks the host whether any world is done (``done.any()``), then
``reset`` checks the reset rows (``_reset_check_done``: three reads) and merges them into the
step's data with ``TensorDict.where(..., pad=0)``, which builds a device scalar per key: on
CUDA each read stalls the host until the GPU has finished, so the host can never queue the
policy while the physics runs. With 16,384 worlds some episode ends at nearly every step, so
the ``any()`` test saves no work either. Here the reset runs at every step with the done mask
as ``"_reset"`` (the in-hand envs and every transform of the stack leave worlds outside the
mask as they are) and the merge is one ``torch.where`` per key, the values TorchRL's merge
gives. A key the reset does not write (the finished step's ``"action"`` and the policy's
outputs, which the policy rewrites before it reads them) keeps its value, as in TorchRL's full
reset (its partial one zeroes those rows); a key only the reset writes is zero outside the
mask, as TorchRL's ``pad=0``. The reset is given the done mask alone, as TorchRL's auto-reset
(``select_reset_only``): a reset input carried in the data (the rotation env's
``commanded_axis_id``, a ``state_spec`` key) never reaches an auto-reset, so a world's next
episode is drawn as if nothing were commanded. The env's generator is drawn at every step
(also when no world resets), so CUDA runs are not bit-identical to runs through TorchRL's path.

Used on CUDA; on the CPU, where a host read costs nothing, TorchRL's own path runs unless
``always_reset=True`` (the tests compare the two). A ``TransformedEnv`` calls its base env's
``_reset``, not its ``maybe_reset``, so wrap an in-hand env in ``SyncFreeResetEnv`` (as
``dexhier.training.env_stack.make_env_stack`` does) to keep the stack sync-free too.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv

from dexhier import keys


class SyncFreeAutoReset:
    """Mixin for an ``EnvBase`` (listed before it) whose ``maybe_reset`` reads nothing back.

    The env must expose a root ``"done"`` key and accept a partial ``"_reset"`` of the done
    key's shape (``[N, 1]``) whose all-False value changes nothing (so must every transform's
    ``_reset`` in a ``TransformedEnv``: TorchRL's ``InitTracker``, ``StepCounter`` and
    ``RewardSum`` do; use ``MaskedResetCatFrames`` and ``SyncFreePrimer`` for windows and
    primers, whose TorchRL versions read the mask on the host). TorchRL's reset checks (no world
    still done after its reset) are skipped on this path.

    Attributes:
        always_reset: reset through the done mask at every step (no host reads); None (the
            default) does so on CUDA only and keeps TorchRL's path on the CPU. The price is one
            masked-reset graph per step also when no world is done: nothing at training sizes,
            where some episode ends at nearly every step, but a cost where all episodes run in
            lock-step (an evaluation of a few worlds); set False there.
    """

    always_reset: bool | None = None

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        always = self.always_reset if self.always_reset is not None else self.device.type == "cuda"
        if not always:
            return super().maybe_reset(tensordict)
        if self.reset_keys != [keys.RESET] or keys.DONE not in tensordict.keys():
            raise RuntimeError(f"{type(self).__name__} needs one root done key 'done' (reset keys {self.reset_keys})")
        done = tensordict.get(keys.DONE)
        reset_td = self._reset(tensordict.empty().set(keys.RESET, done.clone()))
        return _merge(tensordict, reset_td, done.reshape(done.shape[0]))


class SyncFreeResetEnv(SyncFreeAutoReset, TransformedEnv):
    """``TransformedEnv`` whose ``maybe_reset`` reads nothing back from the device
    (:class:`SyncFreeAutoReset`).

    Args:
        *args, **kwargs: as ``TransformedEnv`` (base env, transform).
        always_reset: see :class:`SyncFreeAutoReset`.

    Example:
        >>> import warp; warp.config.log_level = warp.LOG_WARNING  # no compile log in the output
        >>> from dexhier.envs import RotationConfig, RotationEnv
        >>> env = SyncFreeResetEnv(RotationEnv(RotationConfig(num_worlds=2, grasp_cache=None)), always_reset=True)
        >>> td = env.reset()
        >>> td["action"] = torch.zeros(2, 16)
        >>> data, next_root = env.step_and_maybe_reset(td)
        >>> tuple(next_root["joint_pos"].shape), bool(next_root["done"].any())
        ((2, 16), False)
    """

    def __init__(self, *args, always_reset: bool | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.always_reset = always_reset


def _merge(tensordict: TensorDictBase, reset_td: TensorDictBase, mask: torch.Tensor) -> TensorDictBase:
    """``tensordict`` with the rows of ``mask`` taken from ``reset_td``, key by key (in place)."""
    old = set(tensordict.keys(True, True))
    for key in set(reset_td.keys(True, True)) - {keys.RESET}:
        fresh = reset_td.get(key)
        value = tensordict.get(key) if key in old else torch.zeros_like(fresh)
        m = mask.reshape(mask.shape[0], *([1] * (fresh.ndim - 1)))
        tensordict.set(key, torch.where(m, fresh, value))
    return tensordict
