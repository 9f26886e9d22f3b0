"""Building the hierarchy (skill + planner [+ estimator]) and its env, shared by stage 1,
stage 2 and evaluation.

The env stack follows the skill: the joint history is as long as the skill reads (teacher 3,
student 30), the planner gets 6 steps of noisy object pose, the student gets depth (blank,
with a warning, when the env renders none), and the recurrent primers of every module are
appended.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs import Transform

from dexhier.envs import ReorientConfig
from dexhier.modules import (
    HierarchicalPolicy,
    PlannerConfig,
    PlannerStateSource,
    StateEstimator,
    make_planner_actor,
    make_planner_critic,
)
from dexhier.stages.skills import autocast_dtype, history_steps_of, skill_config_of
from dexhier.training.env_factory import blank_depth_shape, make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack

PLANNER_LATENT = "follows the skill's z: skill.options.latent_dim, or the skill checkpoint's"


def reorient_env(env: ReorientConfig, *, device: torch.device, seed: int, joint_history: int,
                 object_history: int, uses_depth: bool, consumer: str, extra: Sequence[Transform] = ()):  # fmt: skip
    """The reorientation env of ``env`` with the shared stack (see the module docstring)."""
    base = make_env(env, device=str(device), seed=seed)
    blank = blank_depth_shape(base, consumer=consumer) if uses_depth else None
    stack = EnvStackConfig(joint_history=joint_history, object_history=object_history, blank_depth=blank)
    return make_env_stack(base, stack, extra=extra)


def skill_primers(skill: TensorDictModuleBase) -> list[Transform]:
    return [skill.make_tensordict_primer()] if hasattr(skill, "make_tensordict_primer") else []


def hierarchy_env(env: ReorientConfig, *, policy: HierarchicalPolicy, skill_spec: dict, device: torch.device,
                  seed: int, extra: Sequence[Transform] = ()):  # fmt: skip
    """The env for ``policy`` (primers of the planner, the skill and the estimator included)."""
    primers = [policy.make_tensordict_primer(), *skill_primers(policy.skill)]
    if policy.estimator is not None:
        primers.append(policy.estimator.make_tensordict_primer())
    joint_history = max(history_steps_of(skill_spec), policy.config.history_steps)
    return reorient_env(env, device=device, seed=seed, joint_history=joint_history,
                        object_history=policy.config.history_steps, uses_depth=skill_spec["kind"] == "student",
                        consumer=f"the {skill_spec['kind']} skill", extra=[*primers, *extra])  # fmt: skip


def make_hierarchy(planner: PlannerConfig, skill: TensorDictModuleBase, *, skill_spec: dict, device: torch.device,
                   estimator: StateEstimator | None = None, skill_autocast: str | None = None) -> HierarchicalPolicy:  # fmt: skip
    """``HierarchicalPolicy`` over a fresh planner of ``planner``, its ``latent_dim`` that of the
    skill's z (``skill_spec``); with ``estimator`` the planner reads estimates; ``skill_autocast``
    ("bf16", "fp16" or None) runs the frozen skill in that precision."""
    latent = skill_config_of(skill_spec).latent_dim
    if estimator is not None and estimator.config.latent_dim != latent:
        raise ValueError(f"model.estimator.latent_dim={estimator.config.latent_dim} but the skill's z has "
                         f"{latent} entries; set model.estimator.latent_dim={latent}")
    cfg = dataclasses.replace(planner, latent_dim=latent)
    return HierarchicalPolicy(make_planner_actor(cfg), skill, config=cfg, estimator=estimator,
                              skill_dtype=autocast_dtype(skill_autocast)).to(device)  # fmt: skip


def planner_critic(cfg: PlannerConfig) -> TensorDictSequential:
    """The planner's critic, fed from the noisy state also on ``"next"`` (where GAE runs it)."""
    return TensorDictSequential(PlannerStateSource(source="noisy"), make_planner_critic(cfg))
