"""Running return statistics for value normalisation (the critic learns in normalised units).

The critic's own output (``"state_value"``) is read as a normalised value.
:class:`NormalizedValueCritic` renames it ``"state_value_norm"`` (what the PPO loss regresses on
the normalised target ``"value_target_norm"``); :class:`DenormalizedCritic` also writes
``"state_value"`` = mean + std · ``state_value_norm`` in return units, which GAE reads.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase
from torch import nn

from dexhier import distributed

NORM_VALUE = "state_value_norm"
NORM_TARGET = "value_target_norm"


class RunningMeanStd(nn.Module):
    """Exponential running mean and variance of a scalar stream (buffers: checkpointed).

    With several ranks (``dexhier.distributed``) each update takes the moments of every rank's
    batch together, so the ranks keep the statistics of the union of their batches.

    Args:
        momentum: weight of each new batch (0 < m ≤ 1); the first batch sets the statistics.
        eps: floor of the standard deviation.
    """

    def __init__(self, *, momentum: float = 0.01, eps: float = 1e-4) -> None:
        super().__init__()
        self.momentum, self.eps = momentum, eps
        self.register_buffer("mean", torch.zeros(()))
        self.register_buffer("var", torch.ones(()))
        self.register_buffer("initialised", torch.zeros((), dtype=torch.bool))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        m = torch.where(self.initialised, self.momentum, 1.0)  # Python scalars: no host-to-device copy
        if distributed.world_size() > 1:  # every rank's batch: the ranks keep one set of statistics
            mean, var, _ = distributed.pooled_mean_var(x)
        else:
            mean, var = x.mean(), x.var(unbiased=False)
        self.mean.lerp_(mean, m)
        self.var.lerp_(var, m)
        self.initialised.fill_(True)

    @property
    def std(self) -> torch.Tensor:
        return self.var.sqrt().clamp_min(self.eps)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std + self.mean


class NormalizedValueCritic(TensorDictModuleBase):
    """Runs ``critic`` (writes ``"state_value"`` [B, 1]) and moves its output to ``NORM_VALUE``.

    Args:
        critic: the value network.
    """

    def __init__(self, critic: TensorDictModuleBase) -> None:
        super().__init__()
        self.critic = critic
        self.in_keys = list(critic.in_keys)
        self.out_keys = [NORM_VALUE]

    def forward(self, tensordict):
        self.critic(tensordict)
        tensordict.rename_key_("state_value", NORM_VALUE)
        return tensordict


class DenormalizedCritic(TensorDictModuleBase):
    """Writes ``NORM_VALUE`` (the critic's raw output) and ``"state_value"`` in return units.

    Args:
        critic: a :class:`NormalizedValueCritic`.
        stats: the :class:`RunningMeanStd` of the value targets.
    """

    def __init__(self, critic: NormalizedValueCritic, stats: RunningMeanStd) -> None:
        super().__init__()
        self.critic, self.stats = critic, stats
        self.in_keys = list(critic.in_keys)
        self.out_keys = [NORM_VALUE, "state_value"]

    def forward(self, tensordict):
        self.critic(tensordict)
        tensordict.set("state_value", self.stats.denormalize(tensordict.get(NORM_VALUE)))
        return tensordict
