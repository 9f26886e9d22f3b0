"""Run policies for one episode per world and measure the figures of the evaluation tables.

Rows: (policy, protocol, state) with ``state`` "noisy" (stage 1: noisy ground truth) or
"estimate" (stage 2: the estimator drives the planner; the heuristic planner reads it through
``PlannerStateHeuristic``, the baseline through ``EstimateFedActor``). Columns: ``success``
(fraction of episodes that reached the goal at any step: with ``terminate_on_success`` that
step ends the episode), ``dropped`` (fraction that ended with the object out of the hand,
never at the goal), ``final_distance`` (rad, at the episode's last step), and the smoothness
metrics ``torque``, ``work``, ``dof_acc``, ``dof_vel``, ``lin_vel`` (per-step means; the paper
prints Work and LinVel ×10). One world runs one episode (num_worlds = episodes): its first
one. The env resets a world whose object dropped (or whose physics faulted) and runs on, and
what follows is another episode, so it is left out. A faulted episode counts as a failure, its
faulted step is left out of the means, and ``sim_faults`` reports how many there were.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch
from torchrl.envs import Transform
from torchrl.envs.utils import ExplorationType, set_exploration_type

from dexhier import keys
from dexhier.config import dataclass_from
from dexhier.envs import ReorientConfig
from dexhier.modules import (
    EstimatorConfig,
    HeuristicPlanner,
    HierarchicalPolicy,
    PlannerConfig,
    PlannerStateHeuristic,
    StateEstimator,
)
from dexhier.stages.hierarchy import hierarchy_env, reorient_env
from dexhier.training.checkpoint import load_checkpoint

METRICS = ("torque", "work", "dof_acc", "dof_vel", "lin_vel")


@torch.no_grad()
def run_episodes(env, policy, steps: int) -> dict[str, float]:
    """One deterministic episode per world; returns the table's figures."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(steps, policy, break_when_any_done=False)
    return episode_figures(data.get("next"))


def episode_figures(nxt) -> dict[str, float]:
    """The table's figures from a rollout's ``"next"`` entries ``[N, T]``: each world's first
    episode only, faulted steps out of the means (see the module docstring)."""
    done = _steps(nxt.get(keys.DONE))
    first = (done.cumsum(1) - done.long()) == 0  # [N, T]: no episode end before this step
    last = first.sum(1) - 1  # the first episode's last step in each world
    faults = _steps(nxt.get(keys.SIM_FAULTS)) > 0
    kept = first & ~faults
    success = (_steps(nxt.get(keys.SUCCESS)) & kept).any(dim=1)
    ended_terminated = _steps(nxt.get(keys.TERMINATED)).gather(1, last[:, None])[:, 0]
    row = {"success": float(success.float().mean()),
           "dropped": float((ended_terminated & ~success).float().mean()),
           "final_distance": float(_steps(nxt.get(keys.GOAL_DISTANCE)).gather(1, last[:, None]).mean()),
           "sim_faults": int((faults & first).sum())}  # fmt: skip
    w = kept.float()
    row.update({m: float((_steps(nxt.get(keys.info_key(m))) * w).sum() / w.sum().clamp_min(1)) for m in METRICS})
    return row


def _steps(x: torch.Tensor) -> torch.Tensor:
    """``[N, T]`` from a rollout entry ``[N, T]`` or ``[N, T, 1]``."""
    return x.squeeze(-1) if x.dim() == 3 else x


def with_goal(env: ReorientConfig, protocol: str, episodes: int, **noise: float) -> ReorientConfig:
    """``env`` with the goal ``protocol``, one world per episode and the pose ``noise`` given."""
    return dataclasses.replace(env, goal=protocol, num_worlds=episodes, **noise)


def heuristic_policy(skill, planner_cfg: PlannerConfig, threshold: float, device, *,
                     estimator: StateEstimator | None = None) -> HierarchicalPolicy:
    """The heuristic planner over ``skill`` with the learnt planner's config (its history and
    latent widths); with ``estimator`` it reads the estimate (stage 2)."""
    planner = PlannerStateHeuristic(HeuristicPlanner(success_threshold=threshold))
    return HierarchicalPolicy(planner, skill, config=planner_cfg, estimator=estimator).to(device)


def estimator_from(checkpoint: str, device) -> StateEstimator:
    state = load_checkpoint(checkpoint, map_location=device, extra=["estimator_spec"], modules=["estimator"],
                            producer="train_estimator")  # fmt: skip
    est = StateEstimator(dataclass_from(EstimatorConfig, state["extra"]["estimator_spec"])).to(device)
    est.load_state_dict(state["modules"]["estimator"])
    return est


def evaluate_hierarchy(policy, spec, env: ReorientConfig, *, steps, device, seed) -> dict:
    """A ``HierarchicalPolicy`` (skill spec ``spec``) on the reorientation env of ``env``."""
    stack = hierarchy_env(env, policy=policy, skill_spec=spec, device=device, seed=seed)
    stack.set_seed(seed)
    try:
        return run_episodes(stack, policy, steps)
    finally:
        stack.close()


def evaluate_flat(actor, env: ReorientConfig, *, history_steps: int, uses_depth: bool, steps, device, seed,
                  extra: Sequence[Transform] = ()) -> dict:  # fmt: skip
    """A flat actor (the baseline) on the reorientation env; ``extra`` adds env transforms (primers)."""
    stack = reorient_env(env, device=device, seed=seed, joint_history=history_steps, object_history=history_steps,
                         uses_depth=uses_depth, consumer="the baseline", extra=extra)  # fmt: skip
    stack.set_seed(seed)
    try:
        return run_episodes(stack, actor, steps)
    finally:
        stack.close()
