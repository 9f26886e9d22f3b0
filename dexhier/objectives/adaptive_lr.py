"""HORA's adaptive-KL learning rate: ÷1.5 when KL > 2·target, ×1.5 when KL < target/2."""

from __future__ import annotations

import torch


class AdaptiveKLLearningRate:
    """Keeps the learning rate of an optimizer in step with the measured policy KL.

    The rate stays a 0-d tensor on the optimizer's device, so adapting it needs no host
    synchronisation (``PPOLearner`` steps it once per epoch, as HORA does).

    Args:
        optimizer: its param groups get ``lr`` set (as a tensor) at every :meth:`step`.
        lr: initial learning rate.
        target_kl: the KL aimed for.
        lr_min / lr_max: bounds.
        factor: multiplicative change (HORA: 1.5).

    Example:
        >>> opt = torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))], lr=torch.tensor(5e-3))
        >>> sched = AdaptiveKLLearningRate(opt, lr=5e-3, target_kl=0.02)
        >>> round(float(sched.step(torch.tensor(0.1))), 6)  # KL far above target: lr / 1.5
        0.003333
    """

    def __init__(self, optimizer: torch.optim.Optimizer, *, lr: float, target_kl: float,
                 lr_min: float = 1e-6, lr_max: float = 1e-2, factor: float = 1.5) -> None:
        if factor <= 1:
            raise ValueError(f"factor must be > 1, got {factor}")
        self.optimizer, self.target_kl, self.factor = optimizer, target_kl, factor
        self.lr_min, self.lr_max = lr_min, lr_max
        device = optimizer.param_groups[0]["params"][0].device
        self.lr = torch.tensor(float(lr), device=device)
        self._apply()

    def _apply(self) -> None:
        for group in self.optimizer.param_groups:
            lr = group["lr"]
            if isinstance(lr, torch.Tensor):
                lr.copy_(self.lr)
            else:
                group["lr"] = self.lr.clone()

    def step(self, kl: torch.Tensor) -> torch.Tensor:
        """Update the rate from the measured ``kl`` (0-d tensor); returns the new rate."""
        kl = kl.detach().to(self.lr.device)
        down = torch.clamp(self.lr / self.factor, min=self.lr_min)
        up = torch.clamp(self.lr * self.factor, max=self.lr_max)
        new = torch.where(kl > 2 * self.target_kl, down, torch.where(kl < 0.5 * self.target_kl, up, self.lr))
        self.lr.copy_(new)
        self._apply()
        return self.lr

    def state_dict(self) -> dict:
        return {"lr": self.lr.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.lr.copy_(state["lr"])
        self._apply()
