"""Stage 0a: the privileged teacher skill, PPO on the rotation env (HORA's stage 1).

Config sections: ``env`` (rotation env options), ``stack`` (``joint_history``),
``model.teacher`` (``TeacherConfig`` fields + ``init_std``), ``ppo`` (``PPOConfig``).
Saved modules: ``skill`` (the deterministic teacher, what later stages load), ``actor``,
``critic``.
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig

from dexhier.config import dataclass_from
from dexhier.modules import make_skill_ppo_actor, make_teacher_critic, make_teacher_skill
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.training import StageParts
from dexhier.training.env_factory import make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack
from stages.runner import video_env_options
from stages.skills import skill_spec, teacher_config


def build_teacher_stage(cfg: DictConfig, device: torch.device) -> StageParts:
    stack = dataclass_from(EnvStackConfig, cfg.stack)

    def rotation_env(options):
        return make_env_stack(make_env("rotation", options, device=str(device), seed=int(cfg.seed)), stack)

    env = rotation_env(cfg.env)
    net_cfg = teacher_config(cfg.model.teacher)
    skill = make_teacher_skill(net_cfg)
    actor = make_skill_ppo_actor(skill, init_std=float(cfg.model.teacher.init_std)).to(device)
    critic = make_teacher_critic(net_cfg, obs_norm=skill.module.obs_norm).to(device)
    ppo = dataclass_from(PPOConfig, cfg.ppo)
    learner = PPOLearner(actor, critic, config=ppo, frames_per_batch=int(cfg.env.num_worlds) * int(cfg.horizon),
                         device=device)  # fmt: skip
    return StageParts(env=env, policy=actor, learner=learner, modules={"skill": skill, "actor": actor, "critic": critic},
                      extra={"skill_spec": skill_spec("teacher", cfg.model.teacher)},
                      video_env=lambda: rotation_env(video_env_options(cfg.env)))
