"""Skill distillation (HORA's stage 2, DAgger style): the student regresses the teacher's z
and its action.

Data comes from rollouts of the *student* (its own state distribution); the frozen teacher
labels every collected step. Loss on a flattened minibatch of steps:

    L = mean‖z_student − z_teacher‖² + action_coeff · mean‖a_student − a_teacher‖²

The student re-runs on stored windows (its past depth embeddings are the collected, detached
ones; see ``StudentSkill``), so gradients reach the CNN through the current frame. Both z's are
axis-free (the teacher's from the privileged info, the student's from its history encoding), so
the latent term asks the same z of every commanded axis; the axis reaches only the action head,
which the action term trains.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from dexhier import distributed, keys
from dexhier.modules.recurrent import IS_INIT


@dataclass
class DistillConfig:
    """Distillation settings.

    Args:
        lr: Adam learning rate (HORA: 3e-4).
        action_coeff: weight of the action-imitation term (> 0). HORA's stage 2 regresses z
            alone because its student reuses the teacher's policy head; the student skill here
            computes its action with its own head, which only this term trains.
        epochs: passes over each collected batch.
        minibatch_size: steps per gradient step (must divide the batch).
        max_grad_norm: gradient clip.
    """

    lr: float = 3e-4
    action_coeff: float = 1.0
    epochs: int = 1
    minibatch_size: int = 32768
    max_grad_norm: float = 1.0

    def __post_init__(self) -> None:
        if self.lr <= 0 or self.max_grad_norm <= 0:
            raise ValueError(f"DistillConfig.lr and max_grad_norm must be > 0, got {self.lr}, {self.max_grad_norm}")
        if self.action_coeff <= 0:
            raise ValueError(
                f"DistillConfig.action_coeff must be > 0, got {self.action_coeff}: the student's action head "
                "learns only from the action term, and the rollouts (and the planner later) run that action; "
                "use e.g. distill.action_coeff=1.0")
        if self.epochs < 1 or self.minibatch_size < 1:
            raise ValueError("DistillConfig.epochs and minibatch_size must be >= 1")


class SkillDistiller:
    """Learner of the distillation stage (``update(batch)`` for the training loop).

    With several ranks (``dexhier.distributed``) each rank learns from its own batch and the
    gradients are averaged over the ranks, so every rank takes the same step.

    Args:
        student: the trainable student (writes ``("skill", "z")``, ``("skill", "action")``).
        teacher: the frozen teacher (same outputs from privileged inputs).
        config: :class:`DistillConfig`.
        frames_per_batch: collected frames per batch.
    """

    def __init__(self, student: TensorDictModuleBase, teacher: TensorDictModuleBase, *, config: DistillConfig,
                 frames_per_batch: int) -> None:
        if frames_per_batch % config.minibatch_size:
            raise ValueError(f"DistillConfig.minibatch_size={config.minibatch_size} must divide the batch of "
                             f"{frames_per_batch} frames")
        self.student, self.teacher, self.config = student, teacher.requires_grad_(False).eval(), config
        self.optimizer = torch.optim.Adam(student.parameters(), lr=config.lr)
        self.gradients = distributed.AveragedGradients(self.optimizer, student.parameters())
        self.minibatches = frames_per_batch // config.minibatch_size

    def loss(self, steps: TensorDictBase) -> dict[str, torch.Tensor]:
        """Losses on flat steps ``[B]`` (teacher labels computed here, without gradients)."""
        with torch.no_grad():
            target = self.teacher(steps.select(*self.teacher.in_keys).clone())
        pred = self.student(steps.select(*self.student.in_keys, IS_INIT, strict=False).clone())
        z_loss = (pred.get(keys.SKILL_Z) - target.get(keys.SKILL_Z)).pow(2).sum(-1).mean()
        a_loss = (pred.get(keys.SKILL_ACTION) - target.get(keys.SKILL_ACTION)).pow(2).sum(-1).mean()
        return {"loss_latent": z_loss, "loss_action": a_loss,
                "loss": z_loss + self.config.action_coeff * a_loss}

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        flat = batch.reshape(-1)
        sums: dict[str, torch.Tensor] = {}
        for _ in range(self.config.epochs):
            order = torch.randperm(flat.shape[0], device=flat.device)
            for i in range(self.minibatches):
                idx = order[i * self.config.minibatch_size:(i + 1) * self.config.minibatch_size]
                losses = self.loss(flat[idx])
                self.gradients.zero_()
                losses["loss"].backward()
                self.gradients.average_()  # several ranks: the mean of their gradients
                grad = torch.nn.utils.clip_grad_norm_(self.student.parameters(), self.config.max_grad_norm)
                self.optimizer.step()
                for k, v in {**losses, "grad_norm": grad}.items():
                    sums[k] = sums.get(k, 0.0) + v.detach()
        n = self.config.epochs * self.minibatches
        return {k: v / n for k, v in sums.items()}

    def state_dict(self) -> dict:
        return {"student": self.student.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.student.load_state_dict(state["student"])
        self.optimizer.load_state_dict(state["optimizer"])
