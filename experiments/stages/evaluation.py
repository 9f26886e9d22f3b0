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
import glob
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torchrl.envs import Transform
from torchrl.envs.utils import ExplorationType, set_exploration_type

from dexhier.config import dataclass_from, plain
from dexhier.modules import (
    HeuristicPlanner,
    HierarchicalPolicy,
    PlannerConfig,
    StateEstimator,
)
from dexhier.modules.estimator import EstimatorConfig
from dexhier.training.checkpoint import RECORDS, load_checkpoint, record_dir
from stages.hierarchy import hierarchy_env, reorient_env
from stages.stage2 import PlannerStateHeuristic

METRICS = ("torque", "work", "dof_acc", "dof_vel", "lin_vel")
METRIC_LABELS = {"torque": "Torque", "work": "Work ×10", "dof_acc": "DofAcc", "dof_vel": "DofVel",
                 "lin_vel": "LinVel ×10"}  # fmt: skip
PRINT_SCALE = {"work": 10.0, "lin_vel": 10.0}  # the paper prints Work and LinVel ×10

# The paper's simulation figures, stated once. Success in % (stage 1: noisy state, σ_r = 0.05 rad,
# σ_p = 0.005 m; stage 2: the policy's own estimator), as (mean, std over seeds) where the paper
# gives a std; the smoothness of Table I as printed (lower is better, Work and LinVel ×10); the
# ablation of Fig. 6 left (stage 1, stage 2); Fig. 3's convergence speed-up of the hierarchy.
# They are set beside the SO(3) protocol's rows.
PAPER = {
    "success": {("hierarchy", "noisy"): (88.25, 1.28), ("hierarchy", "estimate"): (75.24, 1.27),
                ("baseline", "noisy"): (87.34, None), ("baseline", "estimate"): (52.32, None)},
    "smoothness": {"hierarchy": {"torque": 0.15, "work": 0.22, "dof_acc": 0.44, "dof_vel": 0.59, "lin_vel": 0.37},
                   "baseline": {"torque": 0.43, "work": 0.78, "dof_acc": 0.55, "dof_vel": 0.79, "lin_vel": 0.47}},
    "ablation": {"no residual, no feedback": (76.37, 58.12), "residual": (83.63, 68.84),
                 "residual + feedback": (88.25, 75.24)},
    "speedup": 8.0,
    "protocol": "so3",
}  # fmt: skip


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
    keys = ["policy", "protocol", "state"] + [k for k in ("level", "seed") if any(k in r for r in rows)]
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
    """``<name>.md``: success % of stage 1 (noisy state) beside stage 2 (estimate) per policy and
    protocol, mean ± sample std over the seeds of the rows."""
    success: dict[tuple, list[float]] = {}
    for r in rows:
        success.setdefault((r["policy"], r["protocol"], r["state"]), []).append(100 * r["success"])
    pairs = dict.fromkeys((r["policy"], r["protocol"]) for r in rows)
    lines = ["| policy | protocol | stage 1 (noisy) success % | stage 2 (estimate) success % |", "|---|---|---|---|"]
    for policy, protocol in pairs:
        cells = [success.get((policy, protocol, s)) for s in ("noisy", "estimate")]
        lines.append(f"| {policy} | {protocol} | " + " | ".join(format_stat(*seed_stats(c)) if c else "—"
                                                             for c in cells) + " |")  # fmt: skip
    path = out_dir / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def checkpoint_list(value, *, option: str) -> list[str]:
    """The checkpoints of an option that takes one checkpoint or a list of them (one per seed):
    null → [], a string → [it]. Each is a path, a run folder or a checkpoint-of-record name."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    values = list(plain(value))
    if any(not isinstance(v, str) or not v for v in values):
        raise ValueError(f"{option} must be a checkpoint (path, run folder or record name) or a list of them, "
                         f"got {values}")
    return values


def seed_stats(values: Sequence[float]) -> tuple[float, float | None]:
    """(mean, sample standard deviation) over seeds; the deviation is None for a single seed."""
    if not values:
        raise ValueError("seed_stats needs at least one value")
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def format_stat(mean: float | None, std: float | None, digits: int = 2) -> str:
    """``mean ± std`` (``mean`` alone without a std, ``—`` without a mean)."""
    if mean is None:
        return "—"
    return f"{mean:.{digits}f}" + ("" if std is None else f" ± {std:.{digits}f}")


# Table I's figures: (label, the evaluation row's state, its column).
TABLE_FIGURES = (("success stage 1 %", "noisy", "success"), ("success stage 2 %", "estimate", "success"),
                 *((f"{METRIC_LABELS[m]} (stage 1)", "noisy", m) for m in METRICS))  # fmt: skip
TABLE_POLICIES = ("hierarchy", "baseline")


def _paper_value(protocol: str, policy: str, state: str, column: str) -> tuple[float | None, float | None]:
    if protocol != PAPER["protocol"]:
        return None, None
    if column == "success":
        return PAPER["success"].get((policy, state), (None, None))
    return PAPER["smoothness"].get(policy, {}).get(column), None


def paper_table(rows: Sequence[Mapping]) -> list[dict]:
    """Table I in long form from the per-seed evaluation rows (``policy``, ``protocol``,
    ``state``, ``seed`` and the figures): one row per (protocol, policy, figure) with the mean
    and sample std over the seeds that have it, their count, and the paper's value (SO(3) only).
    Success is in %, Work and LinVel ×10, as the paper prints them."""
    out = []
    for protocol in dict.fromkeys(r["protocol"] for r in rows):
        for policy in TABLE_POLICIES:
            for label, state, column in TABLE_FIGURES:
                scale = 100.0 if column == "success" else PRINT_SCALE.get(column, 1.0)
                values = [scale * r[column] for r in rows
                          if (r["protocol"], r["policy"], r["state"]) == (protocol, policy, state)]  # fmt: skip
                mean, std = seed_stats(values) if values else (None, None)
                paper, paper_std = _paper_value(protocol, policy, state, column)
                out.append({"protocol": protocol, "policy": policy, "figure": label, "mean": mean, "std": std,
                            "seeds": len(values), "paper": paper, "paper_std": paper_std})  # fmt: skip
    return out


PROTOCOL_TITLES = {"so3": "SO(3) goals", "single": "Single (one axis, π/2 or π)", "multi": "Multi (two axes, π/2 each)"}


def write_paper_table(rows: Sequence[Mapping], out_dir: Path, *, missing: Mapping[str, str] | None = None,
                      name: str = "table1") -> tuple[Path, Path]:  # fmt: skip
    """``<name>.csv`` (:func:`paper_table`) and ``<name>.md``: per protocol, ours beside the
    paper for the hierarchy and the baseline, with the number of seeds behind each column."""
    table = paper_table(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / f"{name}.csv"
    with open(csv_path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]) if table else ["protocol"])
        writer.writeheader()
        writer.writerows(table)
    lines = ["# Table I: success (stage 1 → stage 2) and smoothness, ours beside the paper",
             "", "Mean ± sample std over the seeds (checkpoints) given; smoothness from the stage-1 runs, lower "
             "is better. The paper's figures are set beside the SO(3) protocol."]  # fmt: skip
    for protocol in dict.fromkeys(r["protocol"] for r in table):
        cells = {(r["policy"], r["figure"]): r for r in table if r["protocol"] == protocol}
        seeds = {p: max(cells[(p, label)]["seeds"] for label, _, _ in TABLE_FIGURES) for p in TABLE_POLICIES}
        lines += ["", f"## {PROTOCOL_TITLES.get(protocol, protocol)}: "
                  + ", ".join(f"{p} {seeds[p]} seed{'s' if seeds[p] != 1 else ''}" for p in TABLE_POLICIES), "",
                  "| figure | " + " | ".join(f"{p} | {p} (paper)" for p in TABLE_POLICIES) + " |",
                  "|---|" + "---|---|" * len(TABLE_POLICIES)]  # fmt: skip
        for label, _, _ in TABLE_FIGURES:
            row = [label]
            for policy in TABLE_POLICIES:
                c = cells[(policy, label)]
                row += [format_stat(c["mean"], c["std"]), format_stat(c["paper"], c["paper_std"])]
            lines.append("| " + " | ".join(row) + " |")
    if missing:
        lines += ["", "Missing (not evaluated): " + ", ".join(f"{n} (needs {why})" for n, why in missing.items())]
    md_path = out_dir / f"{name}.md"
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


GLOB_CHARS = frozenset("*?[")


def expand_runs(patterns: Sequence[str], *, needs: str) -> tuple[list[Path], list[str]]:
    """Run folders named by ``patterns`` (folders, glob patterns or the names of checkpoints of
    record, ``"planner"``, ``"baseline"``, …; in order, each once) that hold the file ``needs``,
    and what is missing: a pattern that matches no folder, a folder that does not exist or lacks
    ``needs``."""
    found, missing = [], []
    for pattern in patterns:
        if GLOB_CHARS & set(pattern):
            dirs = sorted(Path(p) for p in glob.glob(pattern) if Path(p).is_dir())
            if not dirs:
                missing.append(f"{pattern} (matches no folder)")
        elif not Path(pattern).exists() and pattern in RECORDS:
            dirs = [record_dir(pattern)]
        else:
            dirs = [Path(pattern)]
        for d in dirs:
            if not (d / needs).exists():
                missing.append(f"{d} (no {needs})")
            elif d not in found:
                found.append(d)
    return found, missing


def run_config(run_dir: Path) -> dict:
    """The resolved configuration a training run recorded (its ``config.yaml``)."""
    from omegaconf import OmegaConf

    path = Path(run_dir) / "config.yaml"
    if not path.exists():
        raise FileNotFoundError(f"{run_dir} holds no config.yaml: is it a training run folder (out_dir of a stage)?")
    return OmegaConf.to_container(OmegaConf.load(path), resolve=True)
