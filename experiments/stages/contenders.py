"""The policies evaluation compares ("contenders"), each from one kind of state.

Names are ``<policy>/<state>``: policy ``hierarchy`` (planner over the skill), ``heuristic``
(the learning-free planner over the same skill) or ``baseline`` (from scratch); state
``noisy`` (stage 1: noisy ground-truth pose) or ``estimate`` (stage 2: the estimator's pose:
the hierarchy's estimator for ``hierarchy`` and ``heuristic``, the baseline's own estimator,
trained on its rollouts without z, for ``baseline``). A contender whose checkpoint is not given
is not built and is listed as missing.
Every contender of one evaluation shares the seed, so they start from the same grasps and goals.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import torch
from omegaconf import DictConfig

from dexhier.modules import StateEstimator, make_from_scratch_actor
from dexhier.objectives.checkpoint import load_checkpoint
from stages.baseline import baseline_config
from stages.estimator import estimator_config, load_baseline, load_hierarchy
from stages.evaluation import estimator_from, evaluate_flat, evaluate_hierarchy, heuristic_policy
from stages.stage2 import EstimateFedActor

POLICIES = ("hierarchy", "heuristic", "baseline")
STATES = ("noisy", "estimate")
KNOWN = tuple(f"{p}/{s}" for p in POLICIES for s in STATES)


@dataclass(frozen=True)
class Contender:
    """One policy evaluated from one kind of state.

    Args:
        policy: ``hierarchy`` | ``heuristic`` | ``baseline``.
        state: ``noisy`` | ``estimate``.
        module: the policy module (a ``HierarchicalPolicy`` or a flat actor).
        run: env options → the figures of :func:`stages.evaluation.run_episodes`.
        skill_spec: the skill's spec for hierarchical policies (None for flat ones).
    """

    policy: str
    state: str
    module: torch.nn.Module
    run: Callable[[Mapping], dict]
    skill_spec: dict | None = None

    @property
    def name(self) -> str:
        return f"{self.policy}/{self.state}"

    def evaluate(self, env_options: Mapping) -> dict:
        """A table row: ``policy``, ``state`` and the figures on ``env_options``."""
        return {"policy": self.policy, "state": self.state, **self.run(env_options)}


def _estimator(cfg: DictConfig, device: torch.device) -> StateEstimator | None:
    """The hierarchy's estimator (reads z), untrained for a smoke run, or None (no stage-2 rows)."""
    if cfg.estimator_checkpoint is not None:
        return estimator_from(cfg.estimator_checkpoint, device)
    if not cfg.allow_untrained:
        warnings.warn("estimator_checkpoint=null: NO hierarchy/heuristic stage-2 (estimate) rows", stacklevel=3)
        return None
    warnings.warn("estimator_checkpoint=null: evaluating an UNTRAINED estimator (smoke)", stacklevel=3)
    return StateEstimator(estimator_config(cfg.model.estimator, skill_feedback=True)).to(device)


def _baseline(cfg: DictConfig, device: torch.device):
    """(actor, FromScratchConfig) or None (with a warning: the table then has no baseline rows)."""
    if cfg.baseline_checkpoint is None:
        if not cfg.allow_untrained:
            warnings.warn("baseline_checkpoint=null: NO baseline rows in the table or the sweeps", stacklevel=3)
            return None
        warnings.warn("baseline_checkpoint=null: evaluating an UNTRAINED baseline (smoke)", stacklevel=3)
        net_cfg = baseline_config(cfg.model.baseline)
        return make_from_scratch_actor(net_cfg).to(device), net_cfg
    actor, net_cfg, _ = load_baseline(cfg.baseline_checkpoint, device)
    return actor, net_cfg


def _baseline_estimator(cfg: DictConfig, device: torch.device, actor) -> StateEstimator | None:
    """The baseline's own estimator (no z, ``baseline_estimator_checkpoint``: a train_estimator
    run on the baseline's rollouts), untrained for a smoke run, or None (no baseline stage-2 row)."""
    path = cfg.get("baseline_estimator_checkpoint")
    if path is None:
        if not cfg.allow_untrained:
            warnings.warn("baseline_estimator_checkpoint=null: NO baseline stage-2 (estimate) row; train the "
                          "baseline's own estimator with train_estimator.py baseline_checkpoint=...", stacklevel=3)
            return None
        warnings.warn("baseline_estimator_checkpoint=null: an UNTRAINED baseline estimator (smoke)", stacklevel=3)
        return StateEstimator(estimator_config(cfg.model.estimator, skill_feedback=False)).to(device)
    state = load_checkpoint(path, map_location=device, modules=["estimator", "actor"], extra=["estimator_spec"],
                            producer="train_estimator with baseline_checkpoint=")  # fmt: skip
    estimator = estimator_from(path, device)
    if estimator.config.use_skill_feedback:
        raise ValueError(f"baseline_estimator_checkpoint={path!r} is a hierarchy's estimator (it reads the skill's z); "
                         "pass a train_estimator run made with baseline_checkpoint=")
    own = actor.state_dict()
    if any(not torch.equal(v, own[k]) for k, v in state["modules"]["actor"].items()):
        warnings.warn(f"baseline_estimator_checkpoint={path!r} was trained on the rollouts of another baseline than "
                      "baseline_checkpoint", stacklevel=3)
    return estimator


def build_contenders(cfg: DictConfig, device: torch.device) -> tuple[dict[str, Contender], dict[str, str]]:
    """Every contender the config can build, by name (see the module docstring), and the
    missing ones: name → what it would need."""
    if cfg.skill.get("autocast") is not None:
        raise ValueError("evaluate runs every contender in full precision, so that one table compares them; "
                         "drop skill.autocast")
    common = dict(steps=int(cfg.episode_length), device=device, seed=int(cfg.seed))
    estimator = _estimator(cfg, device)
    noisy, spec, planner_spec = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=None)
    threshold = float(cfg.env.success_threshold)
    hierarchical = {
        "hierarchy/noisy": noisy,
        "heuristic/noisy": heuristic_policy(noisy.skill, noisy.config, threshold, device),
    }
    missing = {}
    if estimator is not None:
        estimated, _, _ = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=estimator)
        estimated.skill.load_state_dict(noisy.skill.state_dict())
        estimated.planner.load_state_dict(noisy.planner.state_dict())
        hierarchical["hierarchy/estimate"] = estimated
        hierarchical["heuristic/estimate"] = heuristic_policy(noisy.skill, noisy.config, threshold, device,
                                                              estimator=estimator)  # fmt: skip
    else:
        missing.update(dict.fromkeys(("hierarchy/estimate", "heuristic/estimate"), "estimator_checkpoint"))
    out = {}
    for name, module in hierarchical.items():
        policy, state = name.split("/")
        run = functools.partial(evaluate_hierarchy, module, spec, **common)
        out[name] = Contender(policy, state, module, run, skill_spec=spec)
    baseline = _baseline(cfg, device)
    if baseline is None:
        missing.update(dict.fromkeys(("baseline/noisy", "baseline/estimate"), "baseline_checkpoint"))
        return out, missing
    actor, net_cfg = baseline
    flat = functools.partial(evaluate_flat, history_steps=net_cfg.history_steps, uses_depth=net_cfg.use_depth,
                             **common)  # fmt: skip
    out["baseline/noisy"] = Contender("baseline", "noisy", actor, functools.partial(flat, actor))
    baseline_estimator = _baseline_estimator(cfg, device, actor)
    if baseline_estimator is None:
        missing["baseline/estimate"] = "baseline_estimator_checkpoint"
        return out, missing
    fed = EstimateFedActor(baseline_estimator, actor, history_steps=net_cfg.history_steps)
    out["baseline/estimate"] = Contender("baseline", "estimate", fed,
                                         functools.partial(flat, fed, extra=[fed.make_tensordict_primer()]))
    return out, missing


def select(contenders: Mapping[str, Contender], names: Sequence[str], *, purpose: str) -> list[Contender]:
    """The contenders named ``names`` in order; unknown names raise, unbuilt ones warn."""
    unknown = [n for n in names if n not in KNOWN]
    if unknown:
        raise ValueError(f"{purpose}: unknown contender(s) {unknown}; choose from {list(KNOWN)}")
    missing = [n for n in names if n not in contenders]
    if missing:
        warnings.warn(f"{purpose}: {missing} not built (no checkpoint): left out", stacklevel=2)
    return [contenders[n] for n in names if n in contenders]
