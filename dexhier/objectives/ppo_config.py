"""``PPOConfig``: every PPO hyper-parameter, with HORA's values as defaults."""

from __future__ import annotations

from dataclasses import dataclass

ADVANTAGE_NORM_SCOPES = ("batch", "minibatch")
KL_REFERENCES = ("collect", "previous_epoch")


@dataclass
class PPOConfig:
    """PPO settings; defaults are HORA's (IsaacGym, 16,384 envs, horizon 8).

    Args:
        lr: initial Adam learning rate.
        adaptive_kl: adapt the learning rate to ``target_kl`` after every epoch (HORA's rule,
            see ``adaptive_lr.AdaptiveKLLearningRate``); off: constant ``lr``.
        kl_reference: what the schedule's KL is measured against. ``"collect"``: the collecting
            policy, a sampled estimate of KL(π_old ‖ π) that grows over the epochs of an update.
            ``"previous_epoch"`` (HORA): each row's Gaussian as the loss last computed it (in
            the previous epoch; the collecting policy in the first), the analytic KL(π ‖ that),
            so each epoch's change is measured alone. One Gaussian action head only.
        target_kl: the KL the schedule aims for.
        kl_lr_factor: the schedule's step: the rate is divided by it above 2·target and
            multiplied by it below target/2 (HORA: 1.5).
        lr_min / lr_max: bounds of the adapted learning rate.
        epochs: passes over each collected batch.
        minibatch_size: frames per gradient step (must divide the batch; see ``check_batch``).
        gamma / lmbda: discount and GAE λ.
        clip_epsilon: PPO ratio clip.
        clip_value: clip the value update around the old value (HORA: yes, by ``clip_epsilon``).
        critic_coeff: weight of the value loss, as HORA writes it: the loss adds
            0.5 · critic_coeff · mean of the (clipped) squared value error (HORA: 4).
        entropy_coeff: one float, or per-head weights (composite actors) keyed by entropy key.
        bounds_coeff: weight of the penalty on Gaussian means outside ±``bounds_limit``
            (HORA: 1e-4; 0: off; see ``ppo_loss``).
        bounds_limit: where that penalty starts (HORA: 1.1, just outside the [-1, 1] actions).
        max_grad_norm: global gradient-norm clip.
        normalize_advantage: standardise the advantages (to mean 0, std 1).
        advantage_norm_scope: over what: ``"batch"``, each collected batch once, before its
            minibatches (HORA), or ``"minibatch"``, each minibatch (TorchRL's ``ClipPPOLoss``).
        normalize_value: learn the value in running-normalised return units.
        value_norm_momentum: update rate of the return statistics (0 < m ≤ 1).
        cuda_graph: replay each minibatch step (loss, backward, clipping, Adam) as
            one captured CUDA graph instead of launching its few hundred kernels from Python;
            CUDA only. The update is host-bound without it (see ``PPOLearner``).
    """

    lr: float = 5e-3
    adaptive_kl: bool = True
    kl_reference: str = "collect"
    target_kl: float = 0.02
    kl_lr_factor: float = 1.5
    lr_min: float = 1e-6
    lr_max: float = 1e-2
    epochs: int = 5
    minibatch_size: int = 32768
    gamma: float = 0.99
    lmbda: float = 0.95
    clip_epsilon: float = 0.2
    clip_value: bool = True
    critic_coeff: float = 4.0
    entropy_coeff: float | dict = 0.0
    bounds_coeff: float = 1e-4
    bounds_limit: float = 1.1
    max_grad_norm: float = 1.0
    normalize_advantage: bool = True
    advantage_norm_scope: str = "batch"
    normalize_value: bool = True
    value_norm_momentum: float = 0.01
    cuda_graph: bool = False

    def __post_init__(self) -> None:
        positive = ("lr", "target_kl", "lr_min", "lr_max", "clip_epsilon", "max_grad_norm", "value_norm_momentum",
                    "bounds_limit")  # fmt: skip
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"PPOConfig.{name} must be > 0, got {getattr(self, name)}")
        if not self.lr_min <= self.lr <= self.lr_max:
            raise ValueError(f"PPOConfig.lr={self.lr} must lie in [lr_min={self.lr_min}, lr_max={self.lr_max}]")
        if self.epochs < 1 or self.minibatch_size < 1:
            raise ValueError(f"PPOConfig.epochs and minibatch_size must be >= 1, got {self.epochs}, {self.minibatch_size}")
        if not (0 < self.gamma <= 1 and 0 <= self.lmbda <= 1):
            raise ValueError(f"PPOConfig needs 0 < gamma <= 1 and 0 <= lmbda <= 1, got {self.gamma}, {self.lmbda}")
        if self.kl_lr_factor <= 1:
            raise ValueError(f"PPOConfig.kl_lr_factor must be > 1 (a step of the rate), got {self.kl_lr_factor}")
        if self.bounds_coeff < 0:
            raise ValueError(f"PPOConfig.bounds_coeff must be >= 0, got {self.bounds_coeff}")
        if self.critic_coeff < 0:
            raise ValueError(f"PPOConfig.critic_coeff must be >= 0, got {self.critic_coeff}")
        if self.advantage_norm_scope not in ADVANTAGE_NORM_SCOPES:
            raise ValueError(f"PPOConfig.advantage_norm_scope={self.advantage_norm_scope!r}; choose one of "
                             f"{ADVANTAGE_NORM_SCOPES}")
        if self.kl_reference not in KL_REFERENCES:
            raise ValueError(f"PPOConfig.kl_reference={self.kl_reference!r}; choose one of {KL_REFERENCES}")
        if self.value_norm_momentum > 1:
            raise ValueError(f"PPOConfig.value_norm_momentum must be <= 1, got {self.value_norm_momentum}")
        coeffs = self.entropy_coeff.values() if isinstance(self.entropy_coeff, dict) else [self.entropy_coeff]
        if any(c < 0 for c in coeffs):
            raise ValueError(f"PPOConfig.entropy_coeff must be >= 0, got {self.entropy_coeff}")

    def check_batch(self, frames_per_batch: int) -> None:
        """Raise unless ``minibatch_size`` divides ``frames_per_batch`` (= worlds × horizon)."""
        if frames_per_batch % self.minibatch_size:
            raise ValueError(
                f"PPOConfig.minibatch_size={self.minibatch_size} must divide the batch of "
                f"{frames_per_batch} frames (num_worlds x horizon); pick a divisor")

    @property
    def uses_entropy(self) -> bool:
        if isinstance(self.entropy_coeff, dict):
            return any(c > 0 for c in self.entropy_coeff.values())
        return self.entropy_coeff > 0
