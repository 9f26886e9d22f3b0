"""Stage 0b: distil the teacher into the depth + proprioception student on its own rollouts.

Config (:class:`DistillStageConfig`): the run keys, ``env`` (``RotationConfig``), ``teacher``
(``TeacherSource``: the checkpoint, or an untrained teacher for smoke runs), ``model.student``
(``StudentConfig``; ``depth`` is the CNN layout), ``distill`` (``DistillConfig``). Saved
modules: ``skill`` (the student), with ``extra["skill_spec"]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from dexhier.envs import RotationConfig
from dexhier.modules import SkillAsPolicy, StudentConfig, StudentSkill
from dexhier.objectives.distill import DistillConfig, SkillDistiller
from dexhier.stages.config import TrainStageConfig, env_section
from dexhier.stages.runner import Stage, video_env_config
from dexhier.stages.skills import TeacherSource, load_skill, skill_spec
from dexhier.training import StageParts
from dexhier.training.env_factory import blank_depth_shape, make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack


@dataclass(frozen=True, kw_only=True)
class StudentModels:
    """The networks of the distillation stage."""

    student: StudentConfig = field(default_factory=StudentConfig)
    """The student skill."""


@dataclass(frozen=True, kw_only=True)
class DistillStageConfig(TrainStageConfig):
    """``distill_skill``: the run keys and the sections below."""

    stage: str = "distill_skill"
    env: RotationConfig = env_section(RotationConfig)
    """The rotation env."""
    teacher: TeacherSource = field(default_factory=TeacherSource)
    """The frozen teacher that labels the student's rollouts."""
    model: StudentModels = field(default_factory=StudentModels)
    """The networks."""
    distill: DistillConfig = field(default_factory=DistillConfig)
    """Distillation."""


def build_distill_stage(cfg: DistillStageConfig, device: torch.device) -> StageParts:
    teacher, teacher_spec = load_skill(cfg.teacher.checkpoint, device=device, kind="teacher",
                                       allow_untrained=cfg.teacher.allow_untrained, options=cfg.teacher.options,
                                       option="teacher.checkpoint")  # fmt: skip
    if teacher_spec["kind"] != "teacher":
        raise ValueError(f"teacher.checkpoint holds a {teacher_spec['kind']} skill; pass a train_skill_teacher checkpoint")
    student = StudentSkill(cfg.model.student).to(device)

    def rotation_env(env: RotationConfig):
        base = make_env(env, device=str(device), seed=cfg.seed)
        blank = blank_depth_shape(base, consumer="the student skill")
        stack = EnvStackConfig(joint_history=student.config.history_steps, blank_depth=blank)
        return make_env_stack(base, stack, extra=[student.make_tensordict_primer()])

    env = rotation_env(cfg.env)
    learner = SkillDistiller(student, teacher, config=cfg.distill, frames_per_batch=cfg.env.num_worlds * cfg.horizon)
    return StageParts(env=env, policy=SkillAsPolicy(student), learner=learner,
                      modules={"skill": student}, extra={"skill_spec": skill_spec("student", cfg.model.student)},
                      video_env=lambda: rotation_env(video_env_config(cfg.env)))  # fmt: skip


DISTILL = Stage("distill_skill", DistillStageConfig, build_distill_stage)
