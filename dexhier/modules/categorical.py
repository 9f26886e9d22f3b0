"""A categorical distribution whose sampling never makes the host wait for the GPU."""

from __future__ import annotations

import torch
from torch import distributions as D

__all__ = ["SyncFreeCategorical"]


class SyncFreeCategorical(D.Categorical):
    """``torch.distributions.Categorical`` with a sampler free of device-to-host reads.

    ``torch.multinomial`` (behind ``Categorical.sample``) first checks on the host that the
    probabilities are finite and non-negative, which is a device sync on CUDA at every
    collection step. This samples with the exponential race instead (``argmax(p / E)``,
    ``E ~ Exp(1)``), which is the same distribution and what ``torch.multinomial`` itself does
    for one draw after that check. Softmax probabilities need no check; logits that are no
    longer finite mean a diverged network, which the training loop stops on (its losses turn
    non-finite; ``dexhier.training.trainer`` raises at the next log point). Construction and
    ``log_prob`` are sync-free too only without argument validation, which TorchRL turns off
    process-wide when imported (``torch.distributions.Distribution.set_default_validate_args``).

    Args:
        probs / logits: as ``torch.distributions.Categorical`` (batch ``[*B, K]``).

    ``sample(sample_shape)`` returns int64 ``[*sample_shape, *B]``, like ``Categorical``.

    Example:
        >>> d = SyncFreeCategorical(logits=torch.tensor([[0.0, 10.0, 0.0]]))
        >>> d.sample((2,)).shape
        torch.Size([2, 1])
    """

    @property
    def deterministic_sample(self) -> torch.Tensor:
        # TorchRL's DETERMINISTIC exploration looks this up on subclasses (it knows only the
        # exact Categorical class): the most likely class.
        return self.mode

    @torch.no_grad()
    def sample(self, sample_shape: torch.Size | tuple[int, ...] = ()) -> torch.Tensor:
        shape = self._extended_shape(torch.Size(sample_shape))
        probs = self.probs.expand(*shape, self._num_events)
        race = torch.empty_like(probs).exponential_()
        return (probs / race).argmax(-1)
