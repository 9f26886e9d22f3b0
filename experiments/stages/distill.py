"""Stage 0b: distil the teacher into the depth + proprioception student on its own rollouts.

Config sections: ``env`` (rotation env), ``teacher`` (``checkpoint``, ``allow_untrained``,
``options``), ``model.student`` (``StudentConfig``; ``depth`` = the CNN layout), ``distill``
(``DistillConfig``). Saved modules: ``skill`` (the student), with ``extra["skill_spec"]``.
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from dexhier import keys
from dexhier.config import dataclass_from
from dexhier.modules import StudentSkill
from dexhier.objectives.distill import DistillConfig, SkillDistiller
from dexhier.training import StageParts
from dexhier.training.env_factory import blank_depth_shape, make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack
from stages.runner import video_env_options
from stages.skills import load_skill, skill_spec, student_config


class SkillAsPolicy(TensorDictModuleBase):
    """Runs a skill and applies its deterministic action: ``"action"`` = clamp(a_skill, -1, 1).

    Args:
        skill: writes ``("skill", "action")`` [B, 16].
    """

    def __init__(self, skill: TensorDictModuleBase) -> None:
        super().__init__()
        self.skill = skill
        self.in_keys, self.out_keys = list(skill.in_keys), [*skill.out_keys, keys.ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.skill(tensordict)
        tensordict.set(keys.ACTION, tensordict.get(keys.SKILL_ACTION).clamp(-1.0, 1.0))
        return tensordict


def build_distill_stage(cfg: DictConfig, device: torch.device) -> StageParts:
    teacher, teacher_spec = load_skill(cfg.teacher.checkpoint, device=device, kind="teacher",
                                       allow_untrained=bool(cfg.teacher.allow_untrained), options=cfg.teacher.options)
    if teacher_spec["kind"] != "teacher":
        raise ValueError(f"teacher.checkpoint holds a {teacher_spec['kind']} skill; pass a train_skill_teacher checkpoint")
    student = StudentSkill(student_config(cfg.model.student)).to(device)

    def rotation_env(options):
        env = make_env("rotation", options, device=str(device), seed=int(cfg.seed))
        blank = blank_depth_shape(env, consumer="the student skill")
        stack = EnvStackConfig(joint_history=student.config.history_steps, blank_depth=blank)
        return make_env_stack(env, stack, extra=[student.make_tensordict_primer()])

    env = rotation_env(cfg.env)
    learner = SkillDistiller(student, teacher, config=dataclass_from(DistillConfig, cfg.distill),
                             frames_per_batch=int(cfg.env.num_worlds) * int(cfg.horizon))  # fmt: skip
    return StageParts(env=env, policy=SkillAsPolicy(student), learner=learner, modules={"skill": student},
                      extra={"skill_spec": skill_spec("student", cfg.model.student)},
                      video_env=lambda: rotation_env(video_env_options(cfg.env)))
