"""The paper's Fig. 6, collated from training sweeps that already ran: the residual / feedback
ablation (left) and the planner's input ladder (right), ``experiments/sweeps/``.

:func:`collate_fig6` reads each run folder's recorded config, evaluates its planner (and, for
stage 2, the estimator run trained on it) and lists every cell no run fills.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from dexhier.config import dataclass_from
from dexhier.evaluation.paper import PAPER
from dexhier.evaluation.runs import expand_runs, run_config
from dexhier.evaluation.tables import format_stat, seed_stats
from dexhier.modules import PLANNER_INPUT_SETS, PlannerConfig
from dexhier.training.checkpoint import LATEST, checkpoint_file

# (use_residual, use_skill_feedback) -> the ablation's row; the paper's three, then the grid's fourth cell
ABLATION_ROWS = {(False, False): "no residual, no feedback", (True, False): "residual",
                 (True, True): "residual + feedback", (False, True): "feedback, no residual"}  # fmt: skip
PAPER_ABLATION_ROWS = tuple(PAPER["ablation"])


@dataclass(frozen=True)
class CollationConfig:
    """Fig. 6 from the run folders that exist.

    Args:
        planner_runs: ``train_planner`` run folders or glob patterns (the ablation and ladder
            sweeps' runs, every seed). A run fills the ablation row of its (residual, feedback)
            switches if it has the top input set, and the ladder rung of its input set if it has
            both switches on; runs that differ in other options are pooled, so pass those of
            the two sweeps only.
        estimator_runs: ``train_estimator`` run folders or glob patterns; each gives stage 2 of
            the planner run whose ``latest.pt`` its ``planner_checkpoint`` names.
        protocol: goal protocol of the evaluation (so3 | single | multi).
    """

    planner_runs: tuple[str, ...] = ()
    estimator_runs: tuple[str, ...] = ()
    protocol: str = "so3"


def fig6_cells(planner: PlannerConfig) -> list[tuple[str, str]]:
    """The Fig. 6 cells a planner run of this config fills: ``("ablation", row)`` and/or
    ``("ladder", input set)``."""
    cells = []
    if planner.inputs == PlannerConfig().inputs:
        cells.append(("ablation", ABLATION_ROWS[(planner.use_residual, planner.use_skill_feedback)]))
    if planner.use_residual and planner.use_skill_feedback:
        cells.append(("ladder", planner.inputs))
    return cells


def _recorded(run: Path, stage: str, option: str) -> dict:
    recorded = run_config(run)
    if recorded.get("stage") != stage:
        raise ValueError(f"{option}: {run} is a {recorded.get('stage')!r} run; give {stage} run folders")
    return recorded


def _estimators_by_planner(patterns: Sequence[str]) -> tuple[dict[Path, Path], list[str]]:
    """Estimator run per planner checkpoint (resolved path), and the runs left out."""
    runs, missing = expand_runs(patterns, needs=LATEST)
    by_planner: dict[Path, Path] = {}
    for run in runs:
        planner = _recorded(run, "train_estimator", "fig6.estimator_runs").get("planner_checkpoint")
        if planner is None:
            missing.append(f"{run} (not a hierarchy's estimator: it has no planner_checkpoint)")
            continue
        key = checkpoint_file(planner).resolve()
        if key in by_planner:
            raise ValueError(f"fig6.estimator_runs: {by_planner[key]} and {run} were both trained on {planner}; "
                             "give one estimator run per planner run")
        by_planner[key] = run
    return by_planner, missing


def collate_fig6(cfg: CollationConfig, evaluate: Callable[[Path, Path | None], float]) -> tuple[dict, list[str]]:
    """Fig. 6's rows and what is missing.

    ``evaluate(planner_checkpoint, estimator_checkpoint or None)`` gives a planner's success
    (a share) in stage 1 (None: the noisy state) or stage 2 (with that estimator). Returns
    ``{"ablation": rows, "ladder": rows}``, each row: ``figure``, ``row``, per stage
    ``stage1_*``/``stage2_*`` ``mean``, ``std`` (%, over seeds) and ``seeds``, and the paper's
    success where it gives one; and the missing runs and cells, each said in words.
    """
    planners, missing = expand_runs(cfg.planner_runs, needs=LATEST)
    estimators, est_missing = _estimators_by_planner(cfg.estimator_runs)
    missing += [f"estimator run {m}" for m in est_missing]
    values: dict[tuple[str, str], dict[str, list[float]]] = {}
    used = set()
    for run in planners:
        recorded = _recorded(run, "train_planner", "fig6.planner_runs")
        variant = dataclass_from(PlannerConfig, (recorded.get("model") or {}).get("planner"))
        checkpoint = (run / LATEST).resolve()
        estimator = estimators.get(checkpoint)
        stage1 = 100 * evaluate(checkpoint, None)
        stage2 = None if estimator is None else 100 * evaluate(checkpoint, estimator / LATEST)
        used.add(checkpoint)
        for cell in fig6_cells(variant):
            slot = values.setdefault(cell, {"noisy": [], "estimate": [], "no_estimator": []})
            slot["noisy"].append(stage1)
            slot["estimate" if stage2 is not None else "no_estimator"].append(stage2 if stage2 is not None else str(run))
    missing += [f"estimator run {run} (its planner run is not among fig6.planner_runs)"
                for key, run in estimators.items() if key not in used]  # fmt: skip
    expected = {"ablation": [*PAPER_ABLATION_ROWS, *(r for r in ABLATION_ROWS.values() if r not in PAPER_ABLATION_ROWS
                                                     and ("ablation", r) in values)],
                "ladder": list(PLANNER_INPUT_SETS)}  # fmt: skip
    needs = {("ablation", row): f"use_residual={str(k[0]).lower()}, use_skill_feedback={str(k[1]).lower()}, "
                                f"inputs={PlannerConfig().inputs}"
             for k, row in ABLATION_ROWS.items()}  # fmt: skip
    needs.update({("ladder", rung): f"inputs={rung}, use_residual=true, use_skill_feedback=true"
                  for rung in PLANNER_INPUT_SETS})  # fmt: skip
    out = {}
    for figure, rows in expected.items():
        out[figure] = []
        for row in rows:
            slot = values.get((figure, row), {"noisy": [], "estimate": [], "no_estimator": []})
            if not slot["noisy"]:
                missing.append(f"Fig. 6 {figure} '{row}': no train_planner run with {needs[(figure, row)]}")
            elif slot["no_estimator"]:
                missing.append(f"Fig. 6 {figure} '{row}' stage 2: no estimator run for "
                               + ", ".join(slot["no_estimator"]))
            entry = {"figure": figure, "row": row}
            for stage, state in (("stage1", "noisy"), ("stage2", "estimate")):
                mean, std = seed_stats(slot[state]) if slot[state] else (None, None)
                entry.update({f"{stage}_mean": mean, f"{stage}_std": std, f"{stage}_seeds": len(slot[state])})
            paper = PAPER["ablation"].get(row) if figure == "ablation" else None
            entry.update({"paper_stage1": paper[0] if paper else None, "paper_stage2": paper[1] if paper else None})
            out[figure].append(entry)
    return out, missing


FIG6_TITLES = {"ablation": "Fig. 6 left: residual and feedback ablation",
               "ladder": "Fig. 6 right: the planner's input ladder (each rung adds to the one above)"}  # fmt: skip


def write_fig6(tables: Mapping[str, list[dict]], missing: Sequence[str], *, out_dir: Path, plt,
               protocol: str) -> list[Path]:  # fmt: skip
    """``fig6_<figure>.csv`` / ``.md`` (and ``.png`` with matplotlib) for the ablation and the ladder."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for figure, rows in tables.items():
        with open(out_dir / f"fig6_{figure}.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        lines = [f"# {FIG6_TITLES[figure]}", "", f"Success % on {protocol} goals, mean ± sample std over the seeds "
                 "(runs) found; stage 1: noisy state, stage 2: the planner's estimator.", "",
                 "| row | seeds | stage 1 % | stage 2 % | paper stage 1 % | paper stage 2 % |", "|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['row']} | {r['stage1_seeds']}, {r['stage2_seeds']} | "
                         f"{format_stat(r['stage1_mean'], r['stage1_std'])} | {format_stat(r['stage2_mean'], r['stage2_std'])} "
                         f"| {format_stat(r['paper_stage1'], None)} | {format_stat(r['paper_stage2'], None)} |")  # fmt: skip
        mine = [m for m in missing if not m.startswith("Fig. 6 ") or m.startswith(f"Fig. 6 {figure} ")]
        if mine:
            lines += ["", "Missing:", *(f"- {m}" for m in mine)]
        (out_dir / f"fig6_{figure}.md").write_text("\n".join(lines) + "\n")
        written += [out_dir / f"fig6_{figure}.csv", out_dir / f"fig6_{figure}.md"]
        if plt is not None:
            written.append(_plot_fig6(plt, rows, title=FIG6_TITLES[figure], out=out_dir / f"fig6_{figure}.png"))
    return written


def _plot_fig6(plt, rows: list[dict], *, title: str, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(rows) + 1.5), 3.4))
    xs = range(len(rows))
    for shift, stage, label in ((-0.2, "stage1", "stage 1 (noisy)"), (0.2, "stage2", "stage 2 (estimate)")):
        means = [r[f"{stage}_mean"] if r[f"{stage}_mean"] is not None else float("nan") for r in rows]
        errs = [r[f"{stage}_std"] or 0.0 for r in rows]
        ax.bar([x + shift for x in xs], means, width=0.4, yerr=errs, capsize=3, label=label)
        paper = [r[f"paper_{stage}"] for r in rows]
        if any(v is not None for v in paper):
            ax.scatter([x + shift for x, v in zip(xs, paper, strict=True) if v is not None],
                       [v for v in paper if v is not None], marker="_", s=300, color="k", zorder=3,
                       label="paper" if stage == "stage1" else None)  # fmt: skip
    ax.set_xticks(list(xs), [r["row"] for r in rows], rotation=20, fontsize=7)
    ax.set_ylabel("success %"), ax.set_ylim(0, 100), ax.set_title(title, fontsize=8)
    ax.legend(fontsize="x-small")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
