"""The policies evaluation compares ("contenders"), each from one kind of state.

Names are ``<policy>/<state>``: policy ``hierarchy`` (planner over the skill), ``heuristic``
(the learning-free planner over the same skill) or ``baseline`` (from scratch); state
``noisy`` (stage 1: noisy ground-truth pose) or ``estimate`` (stage 2: the estimator's pose:
the hierarchy's estimator for ``hierarchy`` and ``heuristic``, the baseline's own estimator,
trained on its rollouts without z, for ``baseline``). A contender whose checkpoint is not given
is not built and is listed as missing. Each checkpoint option takes one checkpoint or a list,
one per training seed; :func:`build_contenders` builds the contenders of one index.
Every contender of one evaluation shares the seed, so they start from the same grasps and goals.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from dexhier.envs import ReorientConfig
from dexhier.evaluation.episodes import (
    estimator_from,
    evaluate_flat,
    evaluate_hierarchy,
    heuristic_policy,
)
from dexhier.evaluation.runs import checkpoint_list
from dexhier.modules import EstimateFedActor, StateEstimator, make_from_scratch_actor
from dexhier.stages.baseline import load_baseline
from dexhier.stages.estimator import load_hierarchy
from dexhier.training.checkpoint import load_checkpoint

if TYPE_CHECKING:
    from dexhier.evaluation.evaluate import EvaluateConfig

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
        run: env config → the figures of :func:`dexhier.evaluation.episodes.run_episodes`.
        skill_spec: the skill's spec for hierarchical policies (None for flat ones).
    """

    policy: str
    state: str
    module: torch.nn.Module
    run: Callable[[ReorientConfig], dict]
    skill_spec: dict | None = None

    @property
    def name(self) -> str:
        return f"{self.policy}/{self.state}"

    def evaluate(self, env: ReorientConfig) -> dict:
        """A table row: ``policy``, ``state`` and the figures on the env of ``env``."""
        return {"policy": self.policy, "state": self.state, **self.run(env)}


CHECKPOINT_OPTIONS = ("planner_checkpoint", "estimator_checkpoint", "baseline_checkpoint",
                      "baseline_estimator_checkpoint")  # fmt: skip


def checkpoint_lists(cfg: EvaluateConfig) -> dict[str, list[str]]:
    """Each checkpoint option as a list, one entry per seed (see :func:`dexhier.evaluation.runs.checkpoint_list`).

    An estimator list pairs with its policy's list by position (the estimator trained on that
    seed's rollouts), so it is empty or as long as the policy's."""
    lists = {opt: checkpoint_list(getattr(cfg, opt), option=opt) for opt in CHECKPOINT_OPTIONS}
    for est, policy in (("estimator_checkpoint", "planner_checkpoint"),
                        ("baseline_estimator_checkpoint", "baseline_checkpoint")):  # fmt: skip
        if lists[est] and len(lists[est]) != len(lists[policy]):
            raise ValueError(f"{est} has {len(lists[est])} entries and {policy} {len(lists[policy])}: give one "
                             f"{est} per {policy} entry, in the same order (or none)")
    return lists


def seed_count(cfg: EvaluateConfig) -> int:
    """How many seeds (checkpoint indices) an evaluation runs: the longer policy list, or one
    untrained seed for a smoke run (``allow_untrained``) without checkpoints."""
    lists = checkpoint_lists(cfg)
    n = max(len(lists["planner_checkpoint"]), len(lists["baseline_checkpoint"]))
    return n if n or not cfg.allow_untrained else 1


def _entry(values: list[str], seed: int) -> str | None:
    return values[seed] if seed < len(values) else None


def _estimator(path: str | None, cfg: EvaluateConfig, device: torch.device) -> StateEstimator | None:
    """The hierarchy's estimator (reads z), untrained for a smoke run, or None (no stage-2 rows)."""
    if path is not None:
        return estimator_from(path, device)
    if not cfg.allow_untrained:
        warnings.warn("estimator_checkpoint=null: NO hierarchy/heuristic stage-2 (estimate) rows", stacklevel=3)
        return None
    warnings.warn("estimator_checkpoint=null: evaluating an UNTRAINED estimator (smoke)", stacklevel=3)
    return StateEstimator(cfg.model.estimator.resolved(skill_feedback=True)).to(device)


def _baseline(path: str | None, cfg: EvaluateConfig, device: torch.device):
    """(actor, FromScratchConfig) of ``path``, untrained for a smoke run, or None (no baseline rows)."""
    if path is None:
        if not cfg.allow_untrained:
            warnings.warn("baseline_checkpoint=null: NO baseline rows in the table or the sweeps", stacklevel=3)
            return None
        warnings.warn("baseline_checkpoint=null: evaluating an UNTRAINED baseline (smoke)", stacklevel=3)
        return make_from_scratch_actor(cfg.model.baseline).to(device), cfg.model.baseline
    return load_baseline(path, device)


def _baseline_estimator(path: str | None, cfg: EvaluateConfig, device: torch.device, actor) -> StateEstimator | None:
    """The baseline's own estimator (no z; a train_estimator run on the baseline's rollouts),
    untrained for a smoke run, or None (no baseline stage-2 row)."""
    if path is None:
        if not cfg.allow_untrained:
            warnings.warn("baseline_estimator_checkpoint=null: NO baseline stage-2 (estimate) row; train the "
                          "baseline's own estimator with train_estimator.py baseline_checkpoint=...", stacklevel=3)
            return None
        warnings.warn("baseline_estimator_checkpoint=null: an UNTRAINED baseline estimator (smoke)", stacklevel=3)
        return StateEstimator(cfg.model.estimator.resolved(skill_feedback=False)).to(device)
    state = load_checkpoint(path, map_location=device, modules=["estimator", "actor"], extra=["estimator_spec"],
                            producer="train_estimator with baseline_checkpoint=")  # fmt: skip
    estimator = estimator_from(path, device)
    if estimator.config.use_skill_feedback:
        raise ValueError(f"baseline_estimator_checkpoint {path!r} is a hierarchy's estimator (it reads the skill's z); "
                         "pass a train_estimator run made with baseline_checkpoint=")
    own = actor.state_dict()
    if any(not torch.equal(v, own[k]) for k, v in state["modules"]["actor"].items()):
        warnings.warn(f"baseline_estimator_checkpoint {path!r} was trained on the rollouts of another baseline than "
                      "the baseline_checkpoint beside it", stacklevel=3)
    return estimator


def _untrained(cfg: EvaluateConfig):
    return (cfg.skill, cfg.model.planner) if cfg.allow_untrained else None


def _hierarchical(cfg: EvaluateConfig, device: torch.device, planner: str | None, estimator_path: str | None,
                  common: dict) -> tuple[dict[str, Contender], list[str]]:  # fmt: skip
    """The hierarchy and heuristic contenders of one planner (and its estimator); the names
    left out for want of an estimator."""
    estimator = _estimator(estimator_path, cfg, device)
    noisy, spec, _ = load_hierarchy(planner, untrained=_untrained(cfg), device=device, estimator=None)
    threshold = cfg.env.success_threshold
    modules = {"hierarchy/noisy": noisy, "heuristic/noisy": heuristic_policy(noisy.skill, noisy.config, threshold, device)}
    if estimator is not None:
        estimated, _, _ = load_hierarchy(planner, untrained=_untrained(cfg), device=device, estimator=estimator)
        estimated.skill.load_state_dict(noisy.skill.state_dict())
        estimated.planner.load_state_dict(noisy.planner.state_dict())
        modules["hierarchy/estimate"] = estimated
        modules["heuristic/estimate"] = heuristic_policy(noisy.skill, noisy.config, threshold, device,
                                                         estimator=estimator)  # fmt: skip
    out = {}
    for name, module in modules.items():
        policy, state = name.split("/")
        out[name] = Contender(policy, state, module, functools.partial(evaluate_hierarchy, module, spec, **common),
                              skill_spec=spec)  # fmt: skip
    return out, ([] if estimator is not None else ["hierarchy/estimate", "heuristic/estimate"])


def _flat(cfg: EvaluateConfig, device: torch.device, baseline: str | None, estimator_path: str | None,
          common: dict) -> tuple[dict[str, Contender], list[str]]:  # fmt: skip
    """The baseline contenders of one baseline checkpoint (and its own estimator); the names left out."""
    built = _baseline(baseline, cfg, device)
    if built is None:
        return {}, ["baseline/noisy", "baseline/estimate"]
    actor, net_cfg = built
    flat = functools.partial(evaluate_flat, history_steps=net_cfg.history_steps, uses_depth=net_cfg.use_depth,
                             **common)  # fmt: skip
    out = {"baseline/noisy": Contender("baseline", "noisy", actor, functools.partial(flat, actor))}
    estimator = _baseline_estimator(estimator_path, cfg, device, actor)
    if estimator is None:
        return out, ["baseline/estimate"]
    fed = EstimateFedActor(estimator, actor, history_steps=net_cfg.history_steps)
    out["baseline/estimate"] = Contender("baseline", "estimate", fed,
                                         functools.partial(flat, fed, extra=[fed.make_tensordict_primer()]))
    return out, []


def build_contenders(cfg: EvaluateConfig, device: torch.device, *,
                     seed: int = 0) -> tuple[dict[str, Contender], dict[str, str]]:  # fmt: skip
    """The contenders of checkpoint index ``seed`` (see :func:`checkpoint_lists`) by name, and
    the missing ones, name → the option that would give them. A policy whose list is shorter
    than ``seed`` has no contenders at that index (it is not missing: it has fewer seeds)."""
    lists = checkpoint_lists(cfg)
    common = dict(steps=cfg.episode_length, device=device, seed=cfg.seed)
    out, missing = {}, {}
    families = (("planner_checkpoint", "estimator_checkpoint", _hierarchical, ("hierarchy", "heuristic")),
                ("baseline_checkpoint", "baseline_estimator_checkpoint", _flat, ("baseline",)))  # fmt: skip
    for policy_opt, estimator_opt, build, policies in families:
        policy_list, estimator_list = lists[policy_opt], lists[estimator_opt]
        if not policy_list and not cfg.allow_untrained:
            missing.update({f"{p}/{s}": policy_opt for p in policies for s in STATES})
            continue
        if seed >= max(len(policy_list), 1):
            continue
        built, left_out = build(cfg, device, _entry(policy_list, seed), _entry(estimator_list, seed), common)
        out.update(built)
        missing.update(dict.fromkeys(left_out, estimator_opt))
    return out, missing


def planner_success(cfg: EvaluateConfig, device: torch.device, planner: Path, estimator: Path | None, *,
                    env: ReorientConfig) -> float:  # fmt: skip
    """Success (a share) of a planner checkpoint on the env of ``env``: from the noisy state, or
    driven by the estimator checkpoint ``estimator`` (stage 2). For collating Fig. 6."""
    est = None if estimator is None else estimator_from(str(estimator), device)
    policy, spec, _ = load_hierarchy(str(planner), untrained=None, device=device, estimator=est)
    return evaluate_hierarchy(policy, spec, env, steps=cfg.episode_length, device=device,
                              seed=cfg.seed)["success"]  # fmt: skip


def select(contenders: Mapping[str, Contender], names: Sequence[str], *, purpose: str) -> list[Contender]:
    """The contenders named ``names`` in order; unknown names raise, unbuilt ones warn."""
    unknown = [n for n in names if n not in KNOWN]
    if unknown:
        raise ValueError(f"{purpose}: unknown contender(s) {unknown}; choose from {list(KNOWN)}")
    missing = [n for n in names if n not in contenders]
    if missing:
        warnings.warn(f"{purpose}: {missing} not built (no checkpoint): left out", stacklevel=2)
    return [contenders[n] for n in names if n in contenders]
