"""``RunningObsNorm``: HORA's input normalisation, (x − mean) / std clipped to ±5.

The statistics are the exact running mean and variance of every input the module has learnt
from (the parallel form of Welford's update, as rl_games and HORA keep them). They learn only
in a training pass: with the module in training mode *and* autograd on, which is the PPO
update's forward. Rollouts (no autograd), GAE's value pass, evaluation and any frozen copy
(``eval()``) read them without changing them, as HORA updates its statistics on the training
minibatches alone. The update is tensor arithmetic, so it reads nothing back to the host and
can sit inside a captured CUDA graph; the statistics are buffers, saved with the module.
With several ranks (``dexhier.distributed``) each update folds the rows of every rank's pass
(their moments summed in one all-reduce), so every rank keeps the statistics of the union.

``ObsNormView`` lets a second network (the critic) read one network's statistics without
learning from its own pass, so a PPO update counts every row once, as HORA's single
normaliser does.

Example:
    >>> import torch
    >>> norm = RunningObsNorm(2)
    >>> x = torch.tensor([[0.0, 10.0], [2.0, 30.0]])
    >>> with torch.enable_grad():
    ...     y = norm(x)  # learns from x, then normalises it
    >>> [round(v, 2) for v in norm.mean.tolist()], [round(v, 2) for v in y[0].tolist()]
    ([1.0, 20.0], [-1.0, -1.0])
"""

from __future__ import annotations

import torch
from torch import nn

from dexhier import distributed


class RunningObsNorm(nn.Module):
    """Normalises the last dimension of its input by running statistics.

    Args:
        dim: width of the last dimension.
        clip: bound of the normalised values (HORA: 5).
        eps: added to the variance.
    """

    def __init__(self, dim: int, *, clip: float = 5.0, eps: float = 1e-5) -> None:
        super().__init__()
        if dim < 1 or clip <= 0 or eps <= 0:
            raise ValueError(f"RunningObsNorm needs dim >= 1, clip > 0 and eps > 0, got {dim}, {clip}, {eps}")
        self.clip, self.eps = float(clip), float(eps)
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        # a tiny prior count: the first batch sets the statistics almost entirely
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold the rows of ``x`` [..., dim] into the statistics."""
        x = x.reshape(-1, x.shape[-1]).to(self.mean.dtype)
        if distributed.world_size() > 1:  # the rows of every rank's pass: the ranks keep one normaliser
            batch_mean, batch_var, count = distributed.pooled_mean_var(x, dim=0)
            n = count.to(self.count.dtype)
        else:
            n = x.shape[0]
            batch_mean, batch_var = x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        w = (n / total).to(self.mean.dtype)  # the batch's share of all rows seen
        delta = batch_mean - self.mean
        self.mean.add_(delta * w)
        self.var.copy_(self.var * (1 - w) + batch_var * w + delta.square() * w * (1 - w))
        self.count.copy_(total)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` normalised by the current statistics, which it leaves unchanged."""
        return ((x - self.mean) / torch.sqrt(self.var + self.eps)).clamp(-self.clip, self.clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and torch.is_grad_enabled():
            self.update(x)
        return self.normalize(x)


class ObsNormView(nn.Module):
    """Normalises by another module's :class:`RunningObsNorm` and never updates it.

    Args:
        source: the normaliser whose statistics are read (its owner updates them).

    Example:
        >>> import torch
        >>> norm = RunningObsNorm(1)
        >>> view = ObsNormView(norm)
        >>> with torch.enable_grad():
        ...     _ = view(torch.ones(4, 1))
        >>> norm.count.item() < 1  # the view learnt nothing
        True
    """

    def __init__(self, source: RunningObsNorm) -> None:
        super().__init__()
        if not isinstance(source, RunningObsNorm):
            raise TypeError(f"ObsNormView reads a RunningObsNorm, got {type(source).__name__}")
        self.source = source

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.source.normalize(x)
