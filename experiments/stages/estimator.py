"""Stage 2: the state estimator, trained on rollouts of the policy driven by its estimates.

The policy is the hierarchy (``planner_checkpoint``) or the from-scratch baseline
(``baseline_checkpoint``), one of the two:

* hierarchy: ``planner_checkpoint`` is a ``train_planner`` checkpoint (planner + skill;
  ``null`` + ``allow_untrained`` for smoke runs with the planner options of ``model.planner``
  and skill options of ``skill``). The estimator reads the skill's z_t in the rollout (the
  hierarchy runs the skill's latent half first) and again in training, from the collected
  ``("skill", "z")``. Saved modules: ``estimator``, ``planner``, ``skill``.
* baseline: ``baseline_checkpoint`` is a ``train_baseline`` checkpoint; the baseline runs on
  the estimator's pose (``stages.stage2.EstimateFedActor``) and the estimator has no skill
  feedback (a flat policy has no z). Saved modules: ``estimator``, ``actor``.

Config sections: ``env`` (reorient env), ``model.estimator`` (``EstimatorConfig``; its
``use_skill_feedback`` null follows the policy: z for the hierarchy, none for the baseline),
``train`` (``EstimatorTrainConfig``: lr, loss weights, divergence limits). ``extra`` holds the
estimator's resolved config (``estimator_spec``) and the policy's specs.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping

import torch
from omegaconf import DictConfig

from dexhier.config import dataclass_from, plain
from dexhier.modules import EstimatorConfig, StateEstimator, make_from_scratch_actor
from dexhier.objectives.estimator_loss import (
    EstimateDivergenceReset,
    EstimatorLearner,
    EstimatorTrainConfig,
)
from dexhier.training import StageParts
from dexhier.training.checkpoint import load_checkpoint
from stages.baseline import baseline_config
from stages.hierarchy import hierarchy_env, make_hierarchy, reorient_env, spec_options
from stages.skills import build_skill, skill_spec
from stages.stage2 import EstimateFedActor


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


def estimator_config(options: Mapping | None, *, skill_feedback: bool) -> EstimatorConfig:
    """The ``EstimatorConfig`` of ``options`` for a policy with (``skill_feedback``) or without a
    skill z; ``use_skill_feedback`` null or absent follows the policy, and true for a policy
    without z raises (there is no z to read)."""
    opts = dict(plain(options) or {})
    given = opts.pop("use_skill_feedback", None)
    if given and not skill_feedback:
        raise ValueError("model.estimator.use_skill_feedback=true, but the baseline has no skill z to feed the "
                         "estimator; set it to null (or false)")
    return dataclass_from(EstimatorConfig, opts, use_skill_feedback=skill_feedback if given is None else bool(given))


def load_baseline(checkpoint: str, device: torch.device):
    """(actor, ``FromScratchConfig``, spec) of a ``train_baseline`` checkpoint."""
    state = load_checkpoint(checkpoint, map_location=device, extra=["baseline_spec"], modules=["actor"],
                            producer="train_baseline")  # fmt: skip
    net_cfg = baseline_config(state["extra"]["baseline_spec"])
    actor = make_from_scratch_actor(net_cfg).to(device)
    actor.load_state_dict(state["modules"]["actor"])
    return actor, net_cfg, state["extra"]["baseline_spec"]


def build_estimator_stage(cfg: DictConfig, device: torch.device) -> StageParts:
    baseline = cfg.get("baseline_checkpoint")
    if baseline is not None and cfg.planner_checkpoint is not None:
        raise ValueError(f"planner_checkpoint={cfg.planner_checkpoint!r} and baseline_checkpoint={baseline!r}: give "
                         "one, the policy whose rollouts train the estimator (preset=full sets planner_checkpoint; "
                         "add planner_checkpoint=null for the baseline's estimator)")
    train_cfg = dataclass_from(EstimatorTrainConfig, cfg.train)
    reset = EstimateDivergenceReset(max_rot=train_cfg.max_rot, max_pos=train_cfg.max_pos)
    frames = int(cfg.env.num_worlds) * int(cfg.horizon)
    if baseline is not None:
        return _baseline_estimator_stage(cfg, device, str(baseline), train_cfg, reset, frames)
    estimator = StateEstimator(estimator_config(cfg.model.estimator, skill_feedback=True)).to(device)
    policy, spec, planner_spec = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=estimator,
                                                skill_autocast=cfg.skill.autocast)
    policy.planner.requires_grad_(False)
    env = hierarchy_env(cfg.env, policy=policy, skill_spec=spec, device=device, seed=int(cfg.seed), extra=[reset])
    learner = EstimatorLearner(estimator, config=train_cfg, frames_per_batch=frames)
    return StageParts(env=env, policy=policy, learner=learner,
                      modules={"estimator": estimator, "planner": policy.planner, "skill": policy.skill},
                      extra={"skill_spec": spec, "planner_spec": planner_spec,
                             "estimator_spec": dataclasses.asdict(estimator.config),
                             "skill_autocast": cfg.skill.autocast})  # fmt: skip


def _baseline_estimator_stage(cfg: DictConfig, device: torch.device, checkpoint: str, train_cfg, reset,
                              frames: int) -> StageParts:  # fmt: skip
    """The baseline's own estimator (no z) on rollouts of the baseline fed its estimates."""
    if cfg.skill.autocast is not None:
        raise ValueError("skill.autocast applies to a skill; the baseline has none: drop it (skill.autocast=null)")
    actor, net_cfg, baseline_spec = load_baseline(checkpoint, device)
    actor.requires_grad_(False)
    estimator = StateEstimator(estimator_config(cfg.model.estimator, skill_feedback=False)).to(device)
    fed = EstimateFedActor(estimator, actor, history_steps=net_cfg.history_steps)
    env = reorient_env(cfg.env, device=device, seed=int(cfg.seed), joint_history=net_cfg.history_steps,
                       object_history=net_cfg.history_steps, uses_depth=net_cfg.use_depth,
                       consumer="the from-scratch baseline", extra=[fed.make_tensordict_primer(), reset])  # fmt: skip
    learner = EstimatorLearner(estimator, config=train_cfg, frames_per_batch=frames)
    return StageParts(env=env, policy=fed, learner=learner, modules={"estimator": estimator, "actor": actor},
                      extra={"baseline_spec": baseline_spec, "estimator_spec": dataclasses.asdict(estimator.config)})
