"""Estimator training: sign-invariant pose loss, divergence resets and the learner.

Loss per step (ground truth p, q at time t; estimate p̂, q̂):

    L = pos_coeff·‖p̂ − p‖² + quat_coeff·min(‖q̂ − q‖², ‖q̂ + q‖²)

(q and −q are the same rotation). :class:`EstimateDivergenceReset` ends an episode (as a
truncation) when the estimate is off by more than ``max_rot`` rad or ``max_pos`` m, which the
paper needs for convergence.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from dexhier import distributed, keys
from dexhier.modules.recurrent import IS_INIT
from dexhier.rotations import quat_distance


def pose_loss(pos: torch.Tensor, quat: torch.Tensor, pos_true: torch.Tensor, quat_true: torch.Tensor, *,
              pos_coeff: float = 1.0, quat_coeff: float = 1.0) -> torch.Tensor:
    """Mean over the batch of the sign-invariant L2 pose loss (module docstring)."""
    pos_term = (pos - pos_true).pow(2).sum(-1)
    quat_term = torch.minimum((quat - quat_true).pow(2).sum(-1), (quat + quat_true).pow(2).sum(-1))
    return (pos_coeff * pos_term + quat_coeff * quat_term).mean()


def estimate_errors(td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """(position error m, rotation error rad), each ``[*batch]``, of the estimate in ``td``."""
    pos_err = (td.get(keys.ESTIMATE_POS) - td.get(keys.OBJECT_POS)).norm(dim=-1)
    rot_err = quat_distance(td.get(keys.ESTIMATE_QUAT), td.get(keys.OBJECT_QUAT))
    return pos_err, rot_err


class EstimateDivergenceReset(Transform):
    """Env transform: truncate worlds whose estimate (written by the policy) has diverged.

    Reads ``("estimate", "object_pos"/"object_quat")`` and the ground truth of the step's input
    and sets ``("next", "truncated")`` and ``("next", "done")`` where the error exceeds the limits.

    Args:
        max_rot: rotation error limit (rad; paper 0.8). max_pos: position error limit (m; 0.03).
    """

    def __init__(self, *, max_rot: float = 0.8, max_pos: float = 0.03) -> None:
        super().__init__()
        if max_rot <= 0 or max_pos <= 0:
            raise ValueError(f"max_rot and max_pos must be > 0, got {max_rot}, {max_pos}")
        self.max_rot, self.max_pos = max_rot, max_pos

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if keys.ESTIMATE_POS not in tensordict.keys(True):
            raise KeyError("EstimateDivergenceReset needs the policy to write ('estimate', 'object_pos'); "
                           "use a HierarchicalPolicy with an estimator")
        pos_err, rot_err = estimate_errors(tensordict)
        off = ((pos_err > self.max_pos) | (rot_err > self.max_rot)).unsqueeze(-1)
        next_tensordict.set("truncated", next_tensordict.get("truncated") | off)
        next_tensordict.set("done", next_tensordict.get("done") | off)
        return next_tensordict


@dataclass
class EstimatorTrainConfig:
    """Estimator optimisation.

    Args:
        lr: Adam learning rate. pos_coeff / quat_coeff: loss weights (position in m, so a
            larger weight balances it against the quaternion term).
        epochs, minibatch_size: passes and steps per gradient step. max_grad_norm: clip.
        max_rot / max_pos: divergence-reset limits (rad, m).
    """

    lr: float = 3e-4
    pos_coeff: float = 100.0
    quat_coeff: float = 1.0
    epochs: int = 1
    minibatch_size: int = 32768
    max_grad_norm: float = 1.0
    max_rot: float = 0.8
    max_pos: float = 0.03

    def __post_init__(self) -> None:
        for name in ("lr", "pos_coeff", "quat_coeff", "max_grad_norm", "max_rot", "max_pos"):
            if getattr(self, name) <= 0:
                raise ValueError(f"EstimatorTrainConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.epochs < 1 or self.minibatch_size < 1:
            raise ValueError("EstimatorTrainConfig.epochs and minibatch_size must be >= 1")


class EstimatorLearner:
    """Learner of stage 2: one-step pose regression on the collected (detached) windows.

    The estimator re-runs on each collected step's own inputs, the skill's z_t
    (``("skill", "z")``, written by the hierarchy before the estimator ran) included. With
    several ranks (``dexhier.distributed``) the gradients are averaged over the ranks.

    Args:
        estimator: the ``StateEstimator`` being trained.
        config: :class:`EstimatorTrainConfig`.
        frames_per_batch: collected frames per batch.
    """

    def __init__(self, estimator, *, config: EstimatorTrainConfig, frames_per_batch: int) -> None:
        if frames_per_batch % config.minibatch_size:
            raise ValueError(f"minibatch_size={config.minibatch_size} must divide the batch of {frames_per_batch}")
        self.estimator, self.config = estimator, config
        self.optimizer = torch.optim.Adam(estimator.parameters(), lr=config.lr)
        self.gradients = distributed.AveragedGradients(self.optimizer, estimator.parameters())
        self.minibatches = frames_per_batch // config.minibatch_size

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        cfg, flat = self.config, batch.reshape(-1)
        with torch.no_grad():
            pos_err, rot_err = estimate_errors(flat)
        sums: dict[str, torch.Tensor] = {}
        for _ in range(cfg.epochs):
            order = torch.randperm(flat.shape[0], device=flat.device)
            for i in range(self.minibatches):
                steps = flat[order[i * cfg.minibatch_size:(i + 1) * cfg.minibatch_size]]
                pred = self.estimator(steps.select(*self.estimator.in_keys, IS_INIT, strict=False).clone())
                loss = pose_loss(pred.get(keys.ESTIMATE_POS), pred.get(keys.ESTIMATE_QUAT), steps.get(keys.OBJECT_POS),
                                 steps.get(keys.OBJECT_QUAT), pos_coeff=cfg.pos_coeff, quat_coeff=cfg.quat_coeff)
                self.gradients.zero_()
                loss.backward()
                self.gradients.average_()  # several ranks: the mean of their gradients
                grad = torch.nn.utils.clip_grad_norm_(self.estimator.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                for k, v in {"loss_pose": loss, "grad_norm": grad}.items():
                    sums[k] = sums.get(k, 0.0) + v.detach()
        n = cfg.epochs * self.minibatches
        out = {k: v / n for k, v in sums.items()}
        out.update({"rollout_pos_err_cm": 100 * pos_err.mean(), "rollout_rot_err_rad": rot_err.mean(),
                    "diverged": ((pos_err > cfg.max_pos) | (rot_err > cfg.max_rot)).float().mean()})
        return out

    def state_dict(self) -> dict:
        return {"estimator": self.estimator.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.estimator.load_state_dict(state["estimator"])
        self.optimizer.load_state_dict(state["optimizer"])
