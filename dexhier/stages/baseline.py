"""The from-scratch baseline: one flat PPO policy on the reorientation env (no skill).

Its reward is the goal reward plus the rotation skill's penalty terms (``env.w_linvel``,
``w_pose``, ``w_torque``, ``w_work``: the paper trains it with "similar reward and penalty
terms"; the planner's env leaves them 0, its skill brings the smoothness).

Config (:class:`BaselineStageConfig`): the run keys, ``env`` (``ReorientConfig``),
``model.baseline`` (``FromScratchConfig``), ``ppo`` (``PPOConfig``). Saved modules: ``actor``,
``critic``; ``extra["baseline_spec"]``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import torch

from dexhier.config import dataclass_from
from dexhier.envs import ReorientConfig
from dexhier.modules import BaselineCritic, FromScratchConfig, make_from_scratch_actor
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.stages.config import TrainStageConfig, env_section
from dexhier.stages.hierarchy import reorient_env
from dexhier.stages.runner import Stage
from dexhier.training import StageParts
from dexhier.training.checkpoint import load_checkpoint

BASELINE_CONSUMER = "the from-scratch baseline"


@dataclass(frozen=True, kw_only=True)
class BaselineModels:
    """The networks of the baseline stage."""

    baseline: FromScratchConfig = field(default_factory=FromScratchConfig)
    """The flat policy (its critic has the same trunk)."""


@dataclass(frozen=True, kw_only=True)
class BaselineStageConfig(TrainStageConfig):
    """``train_baseline``: the run keys and the sections below."""

    stage: str = "train_baseline"
    env: ReorientConfig = env_section(ReorientConfig)
    """The reorientation env, with HORA's penalty weights (see the module docstring)."""
    model: BaselineModels = field(default_factory=BaselineModels)
    """The networks."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO."""


def baseline_env(env: ReorientConfig, net_cfg: FromScratchConfig, *, device: torch.device, seed: int,
                 extra=()):  # fmt: skip
    """The reorientation env stack a baseline of ``net_cfg`` reads (its histories, depth if it uses it)."""
    return reorient_env(env, device=device, seed=seed, joint_history=net_cfg.history_steps,
                        object_history=net_cfg.history_steps, uses_depth=net_cfg.use_depth,
                        consumer=BASELINE_CONSUMER, extra=extra)  # fmt: skip


def load_baseline(checkpoint: str, device: torch.device):
    """(actor, ``FromScratchConfig``) of a ``train_baseline`` checkpoint."""
    state = load_checkpoint(checkpoint, map_location=device, extra=["baseline_spec"], modules=["actor"],
                            producer="train_baseline")  # fmt: skip
    net_cfg = dataclass_from(FromScratchConfig, state["extra"]["baseline_spec"])
    actor = make_from_scratch_actor(net_cfg).to(device)
    actor.load_state_dict(state["modules"]["actor"])
    return actor, net_cfg


def build_baseline_stage(cfg: BaselineStageConfig, device: torch.device) -> StageParts:
    net_cfg = cfg.model.baseline
    env = baseline_env(cfg.env, net_cfg, device=device, seed=cfg.seed)
    actor = make_from_scratch_actor(net_cfg).to(device)
    critic = BaselineCritic(net_cfg).to(device)
    learner = PPOLearner(actor, critic, config=cfg.ppo, frames_per_batch=cfg.env.num_worlds * cfg.horizon,
                         device=device)  # fmt: skip
    return StageParts(env=env, policy=actor, learner=learner, modules={"actor": actor, "critic": critic},
                      extra={"baseline_spec": dataclasses.asdict(net_cfg)})


BASELINE = Stage("train_baseline", BaselineStageConfig, build_baseline_stage)
