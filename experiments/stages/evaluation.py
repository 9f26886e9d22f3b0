"""Evaluation: run policies for N episodes per protocol and tabulate the paper's figures.

Rows: (policy, protocol, state) with ``state`` "noisy" (stage 1: noisy ground truth) or
"estimate" (stage 2: the estimator drives the planner; for the heuristic planner and the
baseline see ``stages.stage2``). Columns: ``success`` (fraction of
episodes that reached the goal at any step: with ``terminate_on_success`` that step ends the
episode), ``dropped`` (fraction that ended with the object out of the hand, never at the
goal), ``final_distance`` (rad, at the episode's last step), and the smoothness metrics ``torque``, ``work``, ``dof_acc``, ``dof_vel``, ``lin_vel``
(per-step means; the paper prints Work and LinVel ×10). One world runs one episode
(num_worlds = episodes): its first one. The env resets a world whose object dropped (or
whose physics faulted) and runs on, and what follows is another episode, so it is left out.
A faulted episode counts as a failure, its faulted step is left out of the means, and
``sim_faults`` reports how many there were.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torchrl.envs import Transform
from torchrl.envs.utils import ExplorationType, set_exploration_type

from dexhier.modules import (
    HeuristicPlanner,
    HierarchicalPolicy,
    PlannerConfig,
    StateEstimator,
)
from dexhier.modules.estimator import EstimatorConfig
from dexhier.objectives.checkpoint import load_checkpoint
from dexhier.objectives.config_utils import dataclass_from
from stages.hierarchy import hierarchy_env, reorient_env
from stages.stage2 import PlannerStateHeuristic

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
    done = _steps(nxt.get("done"))
    first = (done.cumsum(1) - done.long()) == 0  # [N, T]: no episode end before this step
    last = first.sum(1) - 1  # the first episode's last step in each world
    faults = _steps(nxt.get(("info", "sim_faults"))) > 0
    kept = first & ~faults
    success = (_steps(nxt.get("success")) & kept).any(dim=1)
    ended_terminated = _steps(nxt.get("terminated")).gather(1, last[:, None])[:, 0]
    row = {"success": float(success.float().mean()),
           "dropped": float((ended_terminated & ~success).float().mean()),
           "final_distance": float(_steps(nxt.get("goal_distance")).gather(1, last[:, None]).mean()),
           "sim_faults": int((faults & first).sum())}  # fmt: skip
    w = kept.float()
    row.update({m: float((_steps(nxt.get(("info", m))) * w).sum() / w.sum().clamp_min(1)) for m in METRICS})
    return row


def _steps(x: torch.Tensor) -> torch.Tensor:
    """``[N, T]`` from a rollout entry ``[N, T]`` or ``[N, T, 1]``."""
    return x.squeeze(-1) if x.dim() == 3 else x


def with_goal(env_options: Mapping, protocol: str, episodes: int, **noise) -> dict:
    opts = dict(env_options)
    opts.update(goal=protocol, num_worlds=episodes, **noise)
    return opts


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


def evaluate_hierarchy(policy, spec, env_options, *, steps, device, seed) -> dict:
    """A ``HierarchicalPolicy`` (skill spec ``spec``) on the reorientation env built from ``env_options``."""
    env = hierarchy_env(env_options, policy=policy, skill_spec=spec, device=device, seed=seed)
    env.set_seed(seed)
    try:
        return run_episodes(env, policy, steps)
    finally:
        env.close()


def evaluate_flat(actor, env_options, *, history_steps: int, uses_depth: bool, steps, device, seed,
                  extra: Sequence[Transform] = ()) -> dict:
    """A flat actor (the baseline) on the reorientation env; ``extra`` adds env transforms (primers)."""
    env = reorient_env(env_options, device=device, seed=seed, joint_history=history_steps,
                       object_history=history_steps, uses_depth=uses_depth, consumer="the baseline", extra=extra)
    env.set_seed(seed)
    try:
        return run_episodes(env, actor, steps)
    finally:
        env.close()


def write_table(rows: list[dict], out_dir: Path, name: str = "results", *,
                missing: Mapping[str, str] | None = None) -> tuple[Path, Path]:  # fmt: skip
    """``<name>.csv`` and ``<name>.md`` (Work and LinVel ×10 in the markdown, as the paper).

    Rows carry ``policy``, ``protocol``, ``state`` (and ``level`` in sweeps) and the figures.
    ``missing``: contenders left out (name → the option that would give them), listed under
    the markdown table.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(out_dir / f"{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=cols)
        writer.writeheader()
        writer.writerows(rows)
    keys = ["policy", "protocol", "state"] + (["level"] if any("level" in r for r in rows) else [])
    head = [*keys, "success %", "Torque", "Work ×10", "DofAcc", "DofVel", "LinVel ×10"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([*(str(r.get(k, "")) for k in keys), f"{100 * r['success']:.2f}",
                                        f"{r['torque']:.3f}", f"{10 * r['work']:.3f}", f"{r['dof_acc']:.3f}",
                                        f"{r['dof_vel']:.3f}", f"{10 * r['lin_vel']:.3f}"]) + " |")  # fmt: skip
    if missing:
        lines += ["", "Missing (not evaluated): " + ", ".join(f"{n} (needs {why})" for n, why in missing.items())]
    md = out_dir / f"{name}.md"
    md.write_text("\n".join(lines) + "\n")
    return out_dir / f"{name}.csv", md


def write_stage_table(rows: list[dict], out_dir: Path, name: str = "results_stages") -> Path:
    """``<name>.md``: success % of stage 1 (noisy state) beside stage 2 (estimate) per policy and protocol."""
    success = {(r["policy"], r["protocol"], r["state"]): 100 * r["success"] for r in rows}
    pairs = dict.fromkeys((r["policy"], r["protocol"]) for r in rows)
    lines = ["| policy | protocol | stage 1 (noisy) success % | stage 2 (estimate) success % |", "|---|---|---|---|"]
    for policy, protocol in pairs:
        cells = [success.get((policy, protocol, s)) for s in ("noisy", "estimate")]
        lines.append(f"| {policy} | {protocol} | " + " | ".join("—" if c is None else f"{c:.2f}" for c in cells) + " |")
    path = out_dir / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path
