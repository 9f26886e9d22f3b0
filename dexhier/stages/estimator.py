"""Stage 2: the state estimator, trained on rollouts of the policy driven by its estimates.

The policy is the hierarchy (``planner_checkpoint``) or the from-scratch baseline
(``baseline_checkpoint``), one of the two:

* hierarchy: ``planner_checkpoint`` is a ``train_planner`` checkpoint (planner + skill;
  ``null`` + ``allow_untrained`` for smoke runs with the planner of ``model.planner`` and the
  skill of ``skill``). The estimator reads the skill's z_t in the rollout (the hierarchy runs
  the skill's latent half first) and again in training, from the collected ``("skill", "z")``.
  Saved modules: ``estimator``, ``planner``, ``skill``.
* baseline: ``baseline_checkpoint`` is a ``train_baseline`` checkpoint; the baseline runs on
  the estimator's pose (``dexhier.modules.EstimateFedActor``) and the estimator has no skill
  feedback (a flat policy has no z). Saved modules: ``estimator``, ``actor``.

Config (:class:`EstimatorStageConfig`): the run keys, the checkpoints, ``env``
(``ReorientConfig``), ``skill`` (the untrained skill and ``autocast``), ``model.planner``,
``model.estimator`` (:class:`EstimatorOptions`: ``use_skill_feedback`` null follows the policy),
``train`` (``EstimatorTrainConfig``: lr, loss weights, divergence limits). ``extra`` holds the
estimator's resolved config (``estimator_spec``) and the policy's specs.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import torch

from dexhier.config import dataclass_from
from dexhier.envs import ReorientConfig
from dexhier.modules import EstimateFedActor, EstimatorConfig, PlannerConfig, StateEstimator
from dexhier.objectives.estimator_loss import (
    EstimateDivergenceReset,
    EstimatorLearner,
    EstimatorTrainConfig,
)
from dexhier.stages.baseline import baseline_env, load_baseline
from dexhier.stages.config import TrainStageConfig, env_section, section
from dexhier.stages.hierarchy import PLANNER_LATENT, hierarchy_env, make_hierarchy
from dexhier.stages.runner import Stage
from dexhier.stages.skills import SkillConfig, build_skill, skill_spec
from dexhier.training import StageParts
from dexhier.training.checkpoint import load_checkpoint

SKILL_OF_PLANNER = "the planner checkpoint (planner_checkpoint=) holds its skill"


@dataclass(kw_only=True)
class EstimatorOptions(EstimatorConfig):
    """``EstimatorConfig`` whose skill feedback may follow the policy."""

    use_skill_feedback: bool | None = None
    """f_t ends with the skill's z_t; None: as the policy gives (the hierarchy's z, none for a
    flat policy); true for a policy without z is refused."""

    def resolved(self, *, skill_feedback: bool) -> EstimatorConfig:
        """The ``EstimatorConfig`` for a policy with (``skill_feedback``) or without a skill z."""
        if self.use_skill_feedback and not skill_feedback:
            raise ValueError("model.estimator.use_skill_feedback=true, but the baseline has no skill z to feed the "
                             "estimator; set it to null (or false)")
        given = {f.name: getattr(self, f.name) for f in dataclasses.fields(EstimatorConfig)}
        feedback = skill_feedback if self.use_skill_feedback is None else self.use_skill_feedback
        return EstimatorConfig(**{**given, "use_skill_feedback": feedback})


@dataclass(frozen=True, kw_only=True)
class EstimatorModels:
    """The networks of the estimator stage: the estimator, and the untrained planner of smoke runs."""

    planner: PlannerConfig = section(PlannerConfig, set_by={"latent_dim": PLANNER_LATENT})
    """The untrained planner (``allow_untrained``, no ``planner_checkpoint``)."""
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    """The estimator."""


@dataclass(frozen=True, kw_only=True)
class EstimatorStageConfig(TrainStageConfig):
    """``train_estimator``: the run keys, the policy's checkpoint and the sections below."""

    stage: str = "train_estimator"
    planner_checkpoint: str | None = None
    """A ``train_planner`` checkpoint (path, run folder or "planner" of record): the hierarchy."""
    baseline_checkpoint: str | None = None
    """Or a ``train_baseline`` checkpoint (then ``planner_checkpoint=null``): its own estimator."""
    allow_untrained: bool = False
    """Smoke runs only: with no checkpoint, an untrained planner and skill (``model.planner``, ``skill``)."""
    env: ReorientConfig = env_section(ReorientConfig)
    """The reorientation env."""
    skill: SkillConfig = section(SkillConfig, set_by={"checkpoint": SKILL_OF_PLANNER,
                                                      "allow_untrained": "the top-level allow_untrained="})
    """The untrained skill of smoke runs, and the skill's precision in the rollouts (``autocast``)."""
    model: EstimatorModels = field(default_factory=EstimatorModels)
    """The networks."""
    train: EstimatorTrainConfig = field(default_factory=EstimatorTrainConfig)
    """The estimator's training."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.baseline_checkpoint is not None and self.planner_checkpoint is not None:
            raise ValueError(f"planner_checkpoint={self.planner_checkpoint!r} and baseline_checkpoint="
                             f"{self.baseline_checkpoint!r}: give one, the policy whose rollouts train the "
                             "estimator (preset=full sets planner_checkpoint; add planner_checkpoint=null for the "
                             "baseline's estimator)")
        if self.baseline_checkpoint is not None and self.skill.autocast is not None:
            raise ValueError(f"skill.autocast={self.skill.autocast!r} applies to a skill; the baseline "
                             "(baseline_checkpoint=) has none: drop it (skill.autocast=null)")


def load_hierarchy(planner_checkpoint: str | None, *, untrained: tuple[SkillConfig, PlannerConfig] | None,
                   device: torch.device, estimator: StateEstimator | None, skill_autocast: str | None = None):  # fmt: skip
    """(policy, skill spec, planner spec) from a planner checkpoint or, without one, untrained
    from ``untrained`` (the skill and planner configs of a smoke run; None refuses a missing
    checkpoint); ``skill_autocast`` as in :func:`dexhier.stages.hierarchy.make_hierarchy`."""
    if planner_checkpoint is None:
        if untrained is None:
            raise ValueError("planner_checkpoint is required (a train_planner checkpoint); set it, or "
                             "allow_untrained=true for a smoke run")
        warnings.warn("planner_checkpoint=null: UNTRAINED planner and skill (smoke run only)", stacklevel=2)
        skill_cfg, planner_cfg = untrained
        spec = skill_spec(skill_cfg.kind, skill_cfg.options)
        policy = make_hierarchy(planner_cfg, build_skill(spec).to(device), skill_spec=spec, device=device,
                                estimator=estimator, skill_autocast=skill_autocast)  # fmt: skip
        return policy, spec, dataclasses.asdict(policy.config)
    state = load_checkpoint(planner_checkpoint, map_location=device, extra=["planner_spec", "skill_spec"],
                            modules=["planner", "skill"], producer="train_planner")  # fmt: skip
    extra = state["extra"]
    spec = extra["skill_spec"]
    skill = build_skill(spec).to(device)
    skill.load_state_dict(state["modules"]["skill"])
    policy = make_hierarchy(dataclass_from(PlannerConfig, extra["planner_spec"]), skill, skill_spec=spec,
                            device=device, estimator=estimator, skill_autocast=skill_autocast)  # fmt: skip
    policy.planner.load_state_dict(state["modules"]["planner"])
    return policy, spec, extra["planner_spec"]


def build_estimator_stage(cfg: EstimatorStageConfig, device: torch.device) -> StageParts:
    reset = EstimateDivergenceReset(max_rot=cfg.train.max_rot, max_pos=cfg.train.max_pos)
    frames = cfg.env.num_worlds * cfg.horizon
    if cfg.baseline_checkpoint is not None:
        return _baseline_estimator_stage(cfg, device, reset, frames)
    estimator = StateEstimator(cfg.model.estimator.resolved(skill_feedback=True)).to(device)
    untrained = (cfg.skill, cfg.model.planner) if cfg.allow_untrained else None
    policy, spec, planner_spec = load_hierarchy(cfg.planner_checkpoint, untrained=untrained, device=device,
                                                estimator=estimator, skill_autocast=cfg.skill.autocast)  # fmt: skip
    policy.planner.requires_grad_(False)
    env = hierarchy_env(cfg.env, policy=policy, skill_spec=spec, device=device, seed=cfg.seed, extra=[reset])
    learner = EstimatorLearner(estimator, config=cfg.train, frames_per_batch=frames)
    return StageParts(env=env, policy=policy, learner=learner,
                      modules={"estimator": estimator, "planner": policy.planner, "skill": policy.skill},
                      extra={"skill_spec": spec, "planner_spec": planner_spec,
                             "estimator_spec": dataclasses.asdict(estimator.config),
                             "skill_autocast": cfg.skill.autocast})  # fmt: skip


def _baseline_estimator_stage(cfg: EstimatorStageConfig, device: torch.device, reset, frames: int) -> StageParts:
    """The baseline's own estimator (no z) on rollouts of the baseline fed its estimates."""
    actor, net_cfg = load_baseline(cfg.baseline_checkpoint, device)
    actor.requires_grad_(False)
    estimator = StateEstimator(cfg.model.estimator.resolved(skill_feedback=False)).to(device)
    fed = EstimateFedActor(estimator, actor, history_steps=net_cfg.history_steps)
    env = baseline_env(cfg.env, net_cfg, device=device, seed=cfg.seed, extra=[fed.make_tensordict_primer(), reset])
    learner = EstimatorLearner(estimator, config=cfg.train, frames_per_batch=frames)
    return StageParts(env=env, policy=fed, learner=learner, modules={"estimator": estimator, "actor": actor},
                      extra={"baseline_spec": dataclasses.asdict(net_cfg),
                             "estimator_spec": dataclasses.asdict(estimator.config)})  # fmt: skip


ESTIMATOR = Stage("train_estimator", EstimatorStageConfig, build_estimator_stage)
