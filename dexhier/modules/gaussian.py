"""Gaussian action heads shared by the skill, the planner's residual and the baseline.

:class:`IndependentNormal` is a diagonal Gaussian whose ``log_prob`` and ``entropy`` are summed
over the action dimension (one number per sample), which is what PPO's ratio and the
composite distribution's per-head entropy need. :class:`LearnedScale` is a state-independent,
learned standard deviation, as in HORA's PPO.

Example:
    >>> import torch
    >>> scale = LearnedScale(16, init_std=0.5)
    >>> dist = IndependentNormal(torch.zeros(2, 16), scale(torch.zeros(2, 16)))
    >>> dist.sample().shape, dist.log_prob(torch.zeros(2, 16)).shape
    (torch.Size([2, 16]), torch.Size([2]))
"""

from __future__ import annotations

import math

import torch
from torch import distributions as D
from torch import nn


class IndependentNormal(D.Independent):
    """Diagonal Gaussian over the last dimension.

    Args:
        loc: mean ``[..., D]``.
        scale: standard deviation ``[..., D]`` (positive).
    """

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor):
        super().__init__(D.Normal(loc, scale), 1)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        # TorchRL's DETERMINISTIC exploration type reads this: the mean.
        return self.base_dist.loc


class LearnedScale(nn.Module):
    """State-independent learned standard deviation, broadcast to the shape of ``loc``.

    Args:
        dim: action width.
        init_std: initial standard deviation (must be positive).
        min_std: lower bound, so PPO cannot collapse the std to zero.
    """

    def __init__(self, dim: int, *, init_std: float = 1.0, min_std: float = 1e-4):
        super().__init__()
        if init_std <= 0 or min_std <= 0:
            raise ValueError(f"init_std and min_std must be positive, got {init_std}, {min_std}")
        self.log_std = nn.Parameter(torch.full((dim,), math.log(init_std)))
        self.min_std = min_std

    def forward(self, loc: torch.Tensor) -> torch.Tensor:
        return self.log_std.exp().clamp_min(self.min_std).expand_as(loc)
