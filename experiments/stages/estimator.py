"""Stage 2: the state estimator, trained on rollouts of the planner driven by its estimates.

Config sections: ``env`` (reorient env), ``planner_checkpoint`` (a ``train_planner``
checkpoint: planner + skill; ``null`` + ``allow_untrained`` for smoke runs with the planner
options of ``model.planner`` and skill options of ``skill``), ``model.estimator``
(``EstimatorConfig``), ``train`` (``EstimatorTrainConfig``: lr, loss weights, divergence
limits). Saved modules: ``estimator``, ``planner``, ``skill``. The estimator reads the skill's
z_t in the rollout (the hierarchy runs the skill's latent half first) and again in training,
from the collected ``("skill", "z")``.
"""

from __future__ import annotations

import warnings

import torch
from omegaconf import DictConfig

from dexhier.modules import EstimatorConfig, StateEstimator
from dexhier.objectives import StageParts
from dexhier.objectives.checkpoint import load_checkpoint
from dexhier.objectives.config_utils import dataclass_from
from dexhier.objectives.estimator_loss import (
    EstimateDivergenceReset,
    EstimatorLearner,
    EstimatorTrainConfig,
)
from stages.hierarchy import hierarchy_env, make_hierarchy, spec_options
from stages.skills import build_skill, skill_spec


def load_hierarchy(planner_checkpoint: str | None, cfg: DictConfig, device: torch.device, *,
                   estimator: StateEstimator | None, skill_autocast: str | None = None):
    """(policy, skill spec, planner spec) from a planner checkpoint, or untrained (smoke);
    ``skill_autocast`` as in :func:`stages.hierarchy.make_hierarchy`."""
    if planner_checkpoint is None:
        if not bool(cfg.allow_untrained):
            raise ValueError("planner_checkpoint is required (a train_planner checkpoint); set it, or "
                             "allow_untrained=true for a smoke run")
        warnings.warn("planner_checkpoint=null: UNTRAINED planner and skill (smoke run only)", stacklevel=2)
        spec = skill_spec(str(cfg.skill.kind), cfg.skill.options)
        planner_spec = spec_options(cfg.model.planner)
        policy = make_hierarchy(planner_spec, build_skill(spec["kind"], spec["options"]).to(device),
                                skill_spec=spec, device=device, estimator=estimator, skill_autocast=skill_autocast)
        return policy, spec, planner_spec
    state = load_checkpoint(planner_checkpoint, map_location=device, extra=["planner_spec", "skill_spec"],
                            modules=["planner", "skill"], producer="train_planner")  # fmt: skip
    extra = state["extra"]
    spec = extra["skill_spec"]
    skill = build_skill(spec["kind"], spec["options"]).to(device)
    skill.load_state_dict(state["modules"]["skill"])
    policy = make_hierarchy(extra["planner_spec"], skill, skill_spec=spec, device=device, estimator=estimator,
                            skill_autocast=skill_autocast)
    policy.planner.load_state_dict(state["modules"]["planner"])
    return policy, spec, extra["planner_spec"]


def build_estimator_stage(cfg: DictConfig, device: torch.device) -> StageParts:
    estimator = StateEstimator(dataclass_from(EstimatorConfig, cfg.model.estimator)).to(device)
    policy, spec, planner_spec = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=estimator,
                                                skill_autocast=cfg.skill.autocast)
    policy.planner.requires_grad_(False)
    train_cfg = dataclass_from(EstimatorTrainConfig, cfg.train)
    reset = EstimateDivergenceReset(max_rot=train_cfg.max_rot, max_pos=train_cfg.max_pos)
    env = hierarchy_env(cfg.env, policy=policy, skill_spec=spec, device=device, seed=int(cfg.seed), extra=[reset])
    learner = EstimatorLearner(estimator, config=train_cfg, frames_per_batch=int(cfg.env.num_worlds) * int(cfg.horizon))
    return StageParts(env=env, policy=policy, learner=learner,
                      modules={"estimator": estimator, "planner": policy.planner, "skill": policy.skill},
                      extra={"skill_spec": spec, "planner_spec": planner_spec,
                             "estimator_spec": spec_options(cfg.model.estimator),
                             "skill_autocast": cfg.skill.autocast})  # fmt: skip
