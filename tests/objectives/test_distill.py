"""The distiller trains both of the student's outputs, z and the action it rolls out with."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from dexhier import keys
from dexhier.modules.skill_student import StudentConfig, StudentSkill
from dexhier.modules.skill_teacher import TeacherConfig, make_teacher_skill
from dexhier.objectives.distill import DistillConfig, SkillDistiller


def _steps(n: int, gen: torch.Generator) -> TensorDict:
    def rand(*shape):
        return torch.rand(*shape, generator=gen) * 2 - 1

    return TensorDict({
        keys.history_key(keys.JOINT_POS): rand(n, 30, 16), keys.history_key(keys.JOINT_TARGET): rand(n, 30, 16),
        keys.DEPTH: torch.rand(n, 1, 40, 40, generator=gen), keys.ROT_AXIS: rand(n, 3),
        keys.PRIV_INFO: rand(n, 9),
    }, [n])  # fmt: skip


def test_distiller_lowers_both_losses_and_trains_the_action_rows():
    torch.manual_seed(0)
    student, teacher = StudentSkill(StudentConfig()), make_teacher_skill(TeacherConfig())
    distiller = SkillDistiller(student, teacher, config=DistillConfig(lr=1e-3, minibatch_size=64, epochs=1),
                               frames_per_batch=64)
    batch = _steps(64, torch.Generator().manual_seed(1))
    first = distiller.loss(batch)
    first["loss"].backward()
    assert student.action_head[-1].weight.grad.abs().sum() > 0  # the action head is part of the objective
    assert student.latent_head[-2].weight.grad.abs().sum() > 0  # and so is z's (its last layer is the tanh)
    student.zero_grad(set_to_none=True)
    for _ in range(60):
        metrics = distiller.update(batch.reshape(8, 8))
    assert metrics["loss_latent"] < 0.5 * first["loss_latent"].detach()
    assert metrics["loss_action"] < 0.5 * first["loss_action"].detach()


def test_latent_only_distillation_is_refused():
    with pytest.raises(ValueError, match="action_coeff must be > 0"):
        DistillConfig(action_coeff=0.0)
