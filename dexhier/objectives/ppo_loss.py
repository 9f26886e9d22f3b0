"""``SyncFreeClipPPOLoss``: TorchRL's ``ClipPPOLoss`` without host reads in its forward.

A host read of a device tensor (``if t``, ``.all()``, ``torch.as_tensor(x, device=cuda)``)
makes the host wait for every queued kernel, and it cannot happen inside a CUDA graph at all.
TorchRL 0.14's loss does three kinds per call (``benchmarks/sync_audit.py`` counts them):

* the value-clip threshold is a device buffer, tested with ``if`` twice;
* each analytic entropy of a composite action is tested for finiteness with ``.all()``, to fall
  back to a sampled estimate;
* each per-head entropy weight becomes a device tensor (a host-to-device copy) per call.

Here the threshold is a Python float outside the state dict (it clamps the same), analytic
entropies are used as they are (a Categorical's and a Normal's are finite wherever the
network's outputs are), and the weights multiply as Python floats. Distributions without an
analytic entropy keep TorchRL's sampled estimate.

Two outputs are added (HORA's, which TorchRL lacks): ``"kl"``, a non-negative KL for the
adaptive rate (see :meth:`SyncFreeClipPPOLoss.forward`), and, with ``bounds_coeff > 0``,
``"loss_bounds"``: ``bounds_coeff · mean Σ relu(|μ| − bound)²`` over the means μ of the
Gaussian heads, which keeps unbounded means near the env's [-1, 1] action box. (HORA's own
code clamps both sides with ``clamp_max``, so it pulls every mean towards +1.1; this is the
one-sided penalty that code intends.)

Example:
    >>> import torch
    >>> from torch import nn
    >>> from tensordict.nn import TensorDictModule
    >>> from torchrl.modules import ValueOperator
    >>> from dexhier.modules.skill_policy import make_skill_ppo_actor
    >>> net = TensorDictModule(nn.Linear(3, 2), in_keys=["obs"], out_keys=[("skill", "action")])
    >>> actor = make_skill_ppo_actor(net, action_dim=2, init_std=0.5)
    >>> critic = ValueOperator(nn.Linear(3, 1), in_keys=["obs"])
    >>> loss = SyncFreeClipPPOLoss(actor, critic, clip_value=0.2)
    >>> loss.clip_value, "clip_value" in loss.state_dict()
    (0.2, False)
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase, is_tensor_collection
from tensordict.nn import CompositeDistribution, composite_lp_aggregate
from torchrl.modules.distributions.utils import has_analytic_entropy
from torchrl.objectives import ClipPPOLoss


def _entropy_key(name):
    # TorchRL's naming of a composite head's entropy entry
    return name + "_entropy" if isinstance(name, str) else (*name[:-1], name[-1] + "_entropy")


KL_REF_LOC = ("kl_reference", "loc")  # [B, A]: the reference Gaussian of the ``"kl"`` output
KL_REF_SCALE = ("kl_reference", "scale")
POLICY_LOC, POLICY_SCALE = "policy_loc", "policy_scale"  # [B, A] outputs: this pass's Gaussian, detached


def gaussian_head(dist: torch.distributions.Distribution) -> torch.distributions.Normal:
    """The ``Normal`` of a single-Gaussian action distribution (an ``Independent`` or a bare
    ``Normal``); other distributions are refused."""
    base = dist.base_dist if isinstance(dist, torch.distributions.Independent) else dist
    if not isinstance(base, torch.distributions.Normal):
        raise TypeError(f"ppo.kl_reference=previous_epoch needs a single Gaussian action head; {type(dist).__name__} "
                        "is not one (use ppo.kl_reference=collect)")
    return base


def bounds_penalty(dist: torch.distributions.Distribution, bound: float) -> torch.Tensor:
    """mean over the batch of Σ relu(|μ| − bound)² over the means of ``dist``'s Gaussian heads
    (a composite's categorical heads have no mean to bound)."""
    heads = dist.dists.values() if isinstance(dist, CompositeDistribution) else [dist]
    total = None
    for head in heads:
        base = head.base_dist if isinstance(head, torch.distributions.Independent) else head
        if not isinstance(base, torch.distributions.Normal):
            continue
        term = (head.mean.abs() - bound).clamp_min(0.0).pow(2).sum(-1).mean()
        total = term if total is None else total + term
    if total is None:
        raise TypeError(f"bounds_coeff > 0 needs a Gaussian action head; {type(dist).__name__} has none")
    return total


class SyncFreeClipPPOLoss(ClipPPOLoss):
    """``ClipPPOLoss`` (same arguments, keys and outputs) whose forward reads no tensor back
    to the host; see the module docstring for what differs and why."""

    def __init__(self, *args, clip_value: bool | float | None = None, bounds_coeff: float = 0.0,
                 bounds: float = 1.1, **kwargs) -> None:
        if bounds_coeff < 0 or bounds <= 0:
            raise ValueError(f"bounds_coeff must be >= 0 and bounds > 0, got {bounds_coeff}, {bounds}")
        super().__init__(*args, clip_value=clip_value, **kwargs)
        self.bounds_coeff, self.bounds = float(bounds_coeff), float(bounds)
        self._bounds_loss: torch.Tensor | None = None
        self._reference: tuple[torch.Tensor, torch.distributions.Normal] | None = None
        if self.clip_value is not None:
            # the given float as is (the buffer holds it rounded to float32); True: clip_epsilon
            threshold = float(self.clip_value) if isinstance(clip_value, bool) else float(clip_value)
            del self._buffers["clip_value"]
            self.clip_value = threshold

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """TorchRL's outputs plus ``"kl"`` and ``"kl_collect"``.

        ``"kl_collect"`` is mean(r − 1 − log r) over the minibatch, r = π/π_old with π_old the
        collecting policy. TorchRL's ``"kl_approx"`` is mean(−log r), whose per-minibatch value
        can be negative and is exactly 0 on the first minibatch after a collection;
        ``"kl_collect"`` estimates the same KL(π_old ‖ π) without bias and is never negative. It
        is built from TorchRL's own means (mean r is ``"mean_ratio"``): no extra pass.

        ``"kl"`` is what the adaptive rate follows: ``"kl_collect"``, or, where the minibatch
        carries a reference Gaussian (``KL_REF_LOC`` / ``KL_REF_SCALE`` [B, A]: each row's policy
        as an earlier pass computed it, HORA's reference), the analytic KL(π ‖ reference) summed
        over the action and averaged over the minibatch. Then ``"policy_loc"`` /
        ``"policy_scale"`` [B, A] hold this pass's Gaussian, the next epoch's reference.
        """
        self._bounds_loss = self._reference = None
        out = super().forward(tensordict)
        out.set("kl_collect", (out.get("mean_ratio") - 1.0 + out.get("kl_approx")).clamp_min(0.0))
        if self._reference is None:
            out.set("kl", out.get("kl_collect"))
        else:
            kl, policy = self._reference
            out.update({"kl": kl, POLICY_LOC: policy.loc, POLICY_SCALE: policy.scale})
            self._reference = None
        if self._bounds_loss is not None:  # set by _log_weight, which holds this call's distribution
            out.set("loss_bounds", self._bounds_loss)
            self._bounds_loss = None
        return out

    def _log_weight(self, tensordict, adv_shape):
        result = super()._log_weight(tensordict, adv_shape)
        if self.bounds_coeff > 0:
            self._bounds_loss = self.bounds_coeff * bounds_penalty(result[1], self.bounds)
        if KL_REF_LOC in tensordict.keys(include_nested=True):
            head = gaussian_head(result[1])
            policy = torch.distributions.Normal(head.loc.detach(), head.scale.detach())
            reference = torch.distributions.Normal(tensordict.get(KL_REF_LOC), tensordict.get(KL_REF_SCALE))
            self._reference = torch.distributions.kl_divergence(policy, reference).sum(-1).mean(), policy
        return result

    def load_state_dict(self, state_dict, *args, **kwargs):
        # State dicts of TorchRL's loss (and older checkpoints here) hold the threshold as a buffer.
        return super().load_state_dict({k: v for k, v in state_dict.items() if k != "clip_value"}, *args, **kwargs)

    def _get_entropy(self, dist: torch.distributions.Distribution, adv_shape: torch.Size):
        composite = isinstance(dist, CompositeDistribution)
        heads = dist.dists if composite else {None: dist}
        if not all(has_analytic_entropy(d) for d in heads.values()) or (composite and composite_lp_aggregate()):
            return super()._get_entropy(dist, adv_shape)
        if not composite:
            return dist.entropy().unsqueeze(-1)
        entropy = TensorDict({_entropy_key(k): d.entropy() for k, d in heads.items()}, batch_size=adv_shape)
        return entropy.unsqueeze(-1)

    def _weighted_loss_entropy(self, entropy: torch.Tensor | TensorDictBase) -> torch.Tensor:
        if self._entropy_coeff_map is None or not is_tensor_collection(entropy):
            return super()._weighted_loss_entropy(entropy)
        total = None
        for head, value in entropy.items(include_nested=True, leaves_only=True):
            if head not in self._entropy_coeff_map:
                raise KeyError(f"Missing entropy coeff for head {head!r}; give every head a weight")
            term = -self._entropy_coeff_map[head] * value
            total = term if total is None else total + term
        return total
