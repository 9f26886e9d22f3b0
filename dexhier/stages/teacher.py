"""Stage 0a: the privileged teacher skill, PPO on the rotation env (HORA's stage 1).

Config (:class:`TeacherStageConfig`): the run keys, ``env`` (``RotationConfig``), ``stack``
(``EnvStackConfig``), ``model.teacher`` (``TeacherConfig`` and the actor's ``init_std``), ``ppo``
(``PPOConfig``). Saved modules: ``skill`` (the deterministic teacher, what later stages load),
``actor``, ``critic``; ``extra["skill_spec"]``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import torch

from dexhier.envs import RotationConfig
from dexhier.modules import (
    TeacherConfig,
    make_skill_ppo_actor,
    make_teacher_critic,
    make_teacher_skill,
)
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.stages.config import TrainStageConfig, env_section
from dexhier.stages.runner import Stage, video_env_config
from dexhier.stages.skills import skill_spec
from dexhier.training import StageParts
from dexhier.training.env_factory import make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack


@dataclass(kw_only=True)
class TeacherActorConfig(TeacherConfig):
    """The teacher's network (``TeacherConfig``) and its PPO actor's exploration."""

    init_std: float = 1.0
    """Initial standard deviation of the actor's Gaussian over the skill's action."""

    def network(self) -> TeacherConfig:
        """The skill network's own config (what a checkpoint's ``skill_spec`` holds)."""
        return TeacherConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(TeacherConfig)})


@dataclass(frozen=True, kw_only=True)
class TeacherModels:
    """The networks of the teacher stage."""

    teacher: TeacherActorConfig = field(default_factory=TeacherActorConfig)
    """The teacher skill and its PPO actor."""


@dataclass(frozen=True, kw_only=True)
class TeacherStageConfig(TrainStageConfig):
    """``train_skill_teacher``: the run keys and the sections below."""

    stage: str = "train_skill_teacher"
    env: RotationConfig = env_section(RotationConfig)
    """The rotation env."""
    stack: EnvStackConfig = field(default_factory=EnvStackConfig)
    """The TorchRL stack on the env (the teacher reads ``stack.joint_history`` steps)."""
    model: TeacherModels = field(default_factory=TeacherModels)
    """The networks."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO."""


def build_teacher_stage(cfg: TeacherStageConfig, device: torch.device) -> StageParts:
    def rotation_env(env: RotationConfig):
        return make_env_stack(make_env(env, device=str(device), seed=cfg.seed), cfg.stack)

    env = rotation_env(cfg.env)
    net_cfg = cfg.model.teacher.network()
    skill = make_teacher_skill(net_cfg)
    actor = make_skill_ppo_actor(skill, init_std=cfg.model.teacher.init_std).to(device)
    critic = make_teacher_critic(net_cfg, obs_norm=skill.module.obs_norm).to(device)
    learner = PPOLearner(actor, critic, config=cfg.ppo, frames_per_batch=cfg.env.num_worlds * cfg.horizon,
                         device=device)  # fmt: skip
    return StageParts(env=env, policy=actor, learner=learner,
                      modules={"skill": skill, "actor": actor, "critic": critic},
                      extra={"skill_spec": skill_spec("teacher", net_cfg)},
                      video_env=lambda: rotation_env(video_env_config(cfg.env)))  # fmt: skip


TEACHER = Stage("train_skill_teacher", TeacherStageConfig, build_teacher_stage)
