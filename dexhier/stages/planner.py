"""Stage 1: the planner, PPO over the frozen skill on the reorientation env (noisy state).

Config (:class:`PlannerStageConfig`): the run keys, ``env`` (``ReorientConfig``; its pose noise
from the ``noise`` group), ``skill`` (``SkillConfig``: the checkpoint, or an untrained skill
for smoke runs, and ``autocast``), ``model.planner`` (``PlannerConfig``: inputs, residual,
feedback, entropy per head; its ``latent_dim`` follows the skill), ``ppo`` (``PPOConfig``: its
entropy weights are the planner's per-head ones, and without a residual its ``bounds_coeff`` is
0, with a warning). Saved modules: ``planner``, ``critic``, ``skill``; ``extra`` holds the specs
stage 2 and ``evaluate`` rebuild them from.

The planner and its critic read the skill's z_t (``("skill", "z")``, written by the hierarchy
in the rollout). GAE also runs the critic on ``"next"``, where it needs z_{t+1}: within an
episode that is the z the rollout wrote at t+1, and after the batch's last step
:class:`PlannerLearner` runs the frozen skill's latent half on the last next observation.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from dexhier import keys
from dexhier.envs import ReorientConfig
from dexhier.modules import HierarchicalPolicy, PlannerConfig
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.stages.config import TrainStageConfig, env_section, section
from dexhier.stages.hierarchy import PLANNER_LATENT, hierarchy_env, make_hierarchy, planner_critic
from dexhier.stages.runner import Stage, video_env_config
from dexhier.stages.skills import SkillConfig, load_skill
from dexhier.training import StageParts

PLANNER_ENTROPY = ("the planner's entropy weights are per head: model.planner.axis_entropy_coeff and "
                   "model.planner.residual_entropy_coeff")


@dataclass(frozen=True, kw_only=True)
class PlannerModels:
    """The networks of the planner stage."""

    planner: PlannerConfig = section(PlannerConfig, set_by={"latent_dim": PLANNER_LATENT})
    """The planner (its critic has the same trunk)."""


@dataclass(frozen=True, kw_only=True)
class PlannerStageConfig(TrainStageConfig):
    """``train_planner``: the run keys and the sections below."""

    stage: str = "train_planner"
    env: ReorientConfig = env_section(ReorientConfig)
    """The reorientation env."""
    skill: SkillConfig = field(default_factory=SkillConfig)
    """The frozen skill the planner drives."""
    model: PlannerModels = field(default_factory=PlannerModels)
    """The networks."""
    ppo: PPOConfig = section(PPOConfig, set_by={"entropy_coeff": PLANNER_ENTROPY})
    """PPO."""


class PlannerLearner(PPOLearner):
    """``PPOLearner`` of the planner of ``policy``; with a critic that reads ``("skill", "z")`` it
    first writes ``("next", "skill", "z")`` [N, T, 8], the z of each next observation.

    Where the episode goes on, the next observation is the root of step t+1, so its z is the
    rollout's z_{t+1}. The batch's last step has no t+1: the frozen skill's latent half runs on
    its next observation (one pass over N worlds, in the hierarchy's ``skill_dtype``). Where an
    episode ended, the next observation was never encoded and z_t stands in for its z (only a
    truncated episode bootstraps from it; a terminated one reads no next value).

    Args:
        policy: the hierarchy whose planner is trained (and whose skill gives z).
        critic: the planner's critic. Other keyword arguments as ``PPOLearner``'s.
    """

    def __init__(self, policy: HierarchicalPolicy, critic: TensorDictModuleBase, **kwargs) -> None:
        super().__init__(policy.planner, critic, **kwargs)
        self.policy = policy
        self.critic_reads_z = keys.SKILL_Z in critic.in_keys

    @torch.no_grad()
    def compute_advantage(self, batch: TensorDictBase) -> TensorDictBase:
        if self.critic_reads_z:
            z = batch.get(keys.SKILL_Z)  # [N, T, 8]
            ended = batch.get(("next", "done"))[:, :-1]  # [N, T-1, 1]
            following = torch.where(ended, z[:, :-1], z[:, 1:])
            last = self.policy.skill_latent(batch.get("next")[:, -1]).get(keys.SKILL_Z)
            batch.set(("next", *keys.SKILL_Z), torch.cat([following, last.unsqueeze(1)], dim=1))
        return super().compute_advantage(batch)


def build_planner_stage(cfg: PlannerStageConfig, device: torch.device) -> StageParts:
    skill, spec = load_skill(cfg.skill.checkpoint, device=device, allow_untrained=cfg.skill.allow_untrained,
                             kind=cfg.skill.kind, options=cfg.skill.options)  # fmt: skip
    policy = make_hierarchy(cfg.model.planner, skill, skill_spec=spec, device=device, skill_autocast=cfg.skill.autocast)
    env = hierarchy_env(cfg.env, policy=policy, skill_spec=spec, device=device, seed=cfg.seed)
    critic = planner_critic(policy.config).to(device)
    fixed = {"entropy_coeff": policy.config.entropy_coeffs()}
    if not policy.config.use_residual and cfg.ppo.bounds_coeff > 0:
        # the bounds penalty is on the residual's Gaussian means: without a residual there are none
        warnings.warn("model.planner.use_residual=false: no Gaussian head, so ppo.bounds_coeff="
                      f"{cfg.ppo.bounds_coeff} has nothing to bound and is set to 0", stacklevel=2)
        fixed["bounds_coeff"] = 0.0
    ppo = dataclasses.replace(cfg.ppo, **fixed)
    learner = PlannerLearner(policy, critic, config=ppo, frames_per_batch=cfg.env.num_worlds * cfg.horizon,
                             device=device)  # fmt: skip
    return StageParts(env=env, policy=policy, learner=learner,
                      modules={"planner": policy.planner, "critic": critic, "skill": skill},
                      extra={"skill_spec": spec, "planner_spec": dataclasses.asdict(policy.config),
                             "skill_autocast": cfg.skill.autocast},
                      video_env=lambda: hierarchy_env(video_env_config(cfg.env), policy=policy, skill_spec=spec,
                                                      device=device, seed=cfg.seed))  # fmt: skip


PLANNER = Stage("train_planner", PlannerStageConfig, build_planner_stage)
