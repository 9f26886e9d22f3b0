"""The paper's Fig. 3: success against agent steps, ours vs the baseline, with the speed-up.

From the training runs' ``curve.csv`` (any seeds and noise levels): per noise level, both
contenders' seed-mean curves and the agent steps each needs to first reach a success level.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexhier.envs import ReorientConfig
from dexhier.evaluation.paper import PAPER
from dexhier.evaluation.runs import expand_runs, run_config
from dexhier.evaluation.tables import format_stat

CURVE_STAGES = {"hierarchy": "train_planner", "baseline": "train_baseline"}


@dataclass(frozen=True)
class CurvesConfig:
    """Fig. 3 from the training runs' ``curve.csv``.

    Args:
        hierarchy: ``train_planner`` run folders or glob patterns (any seeds and noise levels).
        baseline: ``train_baseline`` run folders or glob patterns.
        key: the curve column plotted: ``episode_success``, the share of the batch's finished
            episodes that reached the goal.
        thresholds: success levels at which the agent steps of the two are compared.
        baseline_final_fraction: also compare at this fraction of the baseline's final success
            (the last point of its seed-mean curve); null leaves it out.
    """

    hierarchy: tuple[str, ...] = ()
    baseline: tuple[str, ...] = ()
    key: str = "episode_success"
    thresholds: tuple[float, ...] = (0.85,)
    baseline_final_fraction: float | None = 0.9

    def __post_init__(self) -> None:
        if any(not 0 < t <= 1 for t in self.thresholds):
            raise ValueError(f"training_curves.thresholds are success shares in (0, 1], got {self.thresholds}")
        if self.baseline_final_fraction is not None and not 0 < self.baseline_final_fraction <= 1:
            raise ValueError("training_curves.baseline_final_fraction must be in (0, 1] (or null), "
                             f"got {self.baseline_final_fraction}")


def read_curve(run_dir: Path, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(frames, values) of ``key`` in a run's ``curve.csv``, rows without a value left out."""
    with open(Path(run_dir) / "curve.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    if rows and key not in rows[0]:
        raise KeyError(f"{run_dir}/curve.csv has no column {key!r}; columns: {sorted(rows[0])}")
    pts = [(float(r["frames"]), float(r[key])) for r in rows if r.get(key) not in (None, "", "None")]
    pts = [(f, v) for f, v in pts if math.isfinite(v)]
    return np.array([f for f, _ in pts]), np.array([v for _, v in pts])


def seed_mean_curve(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frames, mean, sample std) over seeds' curves, on the first curve's frames within the range
    every curve covers (the others interpolated linearly there); std is 0 for one curve."""
    curves = [(np.asarray(f, dtype=float), np.asarray(v, dtype=float)) for f, v in curves if len(f)]
    if not curves:
        raise ValueError("no curve has a value")
    lo, hi = max(c[0][0] for c in curves), min(c[0][-1] for c in curves)
    frames = curves[0][0][(curves[0][0] >= lo) & (curves[0][0] <= hi)]
    values = np.stack([np.interp(frames, f, v) for f, v in curves])
    std = values.std(0, ddof=1) if len(curves) > 1 else np.zeros(len(frames))
    return frames, values.mean(0), std


def first_reach(frames: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """The first logged frame at which ``values`` reaches ``level`` (None if it never does)."""
    hit = np.nonzero(values >= level)[0]
    return float(frames[hit[0]]) if len(hit) else None


def speedups(hierarchy: tuple[np.ndarray, np.ndarray], baseline: tuple[np.ndarray, np.ndarray], *,
             thresholds: Sequence[float], baseline_final_fraction: float | None) -> list[dict]:  # fmt: skip
    """Agent steps each seed-mean curve ``(frames, mean)`` needs to first reach each level, and
    their ratio (baseline / hierarchy: how many times faster the hierarchy is; None where either
    never gets there). Levels: ``thresholds``, then ``baseline_final_fraction`` × the
    baseline's final success."""
    levels = [(f"{t:g}", float(t)) for t in thresholds]
    if baseline_final_fraction is not None:
        final = float(baseline[1][-1])
        levels.append((f"{baseline_final_fraction:g} × baseline final ({final:.3f})", baseline_final_fraction * final))
    rows = []
    for label, level in levels:
        h, b = first_reach(*hierarchy, level), first_reach(*baseline, level)
        rows.append({"level": label, "success": level, "hierarchy_steps": h, "baseline_steps": b,
                     "speedup": b / h if h is not None and b is not None and h > 0 else None})  # fmt: skip
    return rows


def noise_of(config: Mapping) -> tuple[float, float]:
    """(σ_r, σ_p) of a run's recorded config; an option it does not record is the env's default."""
    env = config.get("env", {}) or {}
    defaults = {f.name: f.default for f in dataclasses.fields(ReorientConfig)}
    return float(env.get("object_rot_noise", defaults["object_rot_noise"])), float(
        env.get("object_pos_noise", defaults["object_pos_noise"]))


def _noise_label(noise: tuple[float, float]) -> str:
    return f"σr={noise[0]:g} σp={noise[1]:g}"


def training_curves(cfg: CurvesConfig, *, out_dir: Path, plt) -> tuple[list[dict], list[str]]:
    """Fig. 3: per noise level, both contenders' seed-mean success against agent steps (± std
    shaded, with matplotlib: ``fig3_<level>.png``) and the speed-up table (``fig3_speedup.csv``
    / ``.md``). Returns the table's rows and what is missing (runs not found, a contender with no
    run at a noise level)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple[float, float], dict[str, list]] = {}
    missing: list[str] = []
    for contender, stage in CURVE_STAGES.items():
        runs, absent = expand_runs(getattr(cfg, contender), needs="curve.csv")
        missing += [f"{contender} run {m}" for m in absent]
        for run in runs:
            recorded = run_config(run)
            if recorded.get("stage") != stage:
                raise ValueError(f"training_curves.{contender}: {run} is a {recorded.get('stage')!r} run; "
                                 f"give {stage} run folders")
            curve = read_curve(run, cfg.key)
            if not len(curve[0]):
                missing.append(f"{contender} run {run} (no {cfg.key} value in its curve.csv)")
                continue
            groups.setdefault(noise_of(recorded), {}).setdefault(contender, []).append(curve)
    rows = []
    for noise in sorted(groups):
        curves = {c: seed_mean_curve(groups[noise][c]) for c in CURVE_STAGES if c in groups[noise]}
        seeds = {c: len(groups[noise].get(c, [])) for c in CURVE_STAGES}
        missing += [f"{c} runs at {_noise_label(noise)}" for c in CURVE_STAGES if not seeds[c]]
        table = []
        if len(curves) == len(CURVE_STAGES):
            table = speedups(curves["hierarchy"][:2], curves["baseline"][:2], thresholds=cfg.thresholds,
                             baseline_final_fraction=cfg.baseline_final_fraction)  # fmt: skip
        for r in table:
            rows.append({"sigma_r": noise[0], "sigma_p": noise[1], "hierarchy_seeds": seeds["hierarchy"],
                         "baseline_seeds": seeds["baseline"], **r, "paper_speedup": PAPER["speedup"]})  # fmt: skip
        if plt is not None:
            _plot_fig3(plt, curves, seeds, table, key=cfg.key, title=_noise_label(noise),
                       out=out_dir / f"fig3_r{noise[0]:g}_p{noise[1]:g}.png")  # fmt: skip
    _write_speedups(rows, missing, out_dir)
    return rows, missing


def _steps(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.4g}"


def _write_speedups(rows: list[dict], missing: list[str], out_dir: Path) -> None:
    cols = ["sigma_r", "sigma_p", "hierarchy_seeds", "baseline_seeds", "level", "success", "hierarchy_steps",
            "baseline_steps", "speedup", "paper_speedup"]  # fmt: skip
    with open(out_dir / "fig3_speedup.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=cols)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["# Fig. 3: agent steps to first reach a success level (seed-mean curves), and the speed-up",
             "", "| noise | seeds (ours, baseline) | success level | ours: agent steps | baseline: agent steps | "
             "speed-up (baseline / ours) | paper |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {_noise_label((r['sigma_r'], r['sigma_p']))} | {r['hierarchy_seeds']}, {r['baseline_seeds']} "
                     f"| {r['level']} | {_steps(r['hierarchy_steps'])} | {_steps(r['baseline_steps'])} | "
                     f"{format_stat(r['speedup'], None)}{'×' if r['speedup'] is not None else ''} | "
                     f"~{r['paper_speedup']:g}× |")  # fmt: skip
    if missing:
        lines += ["", "Missing: " + "; ".join(missing)]
    (out_dir / "fig3_speedup.md").write_text("\n".join(lines) + "\n")


def _plot_fig3(plt, curves: Mapping, seeds: Mapping, table: list[dict], *, key: str, title: str, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for contender, (frames, mean, std) in curves.items():
        ax.plot(frames, mean, label=f"{contender} ({seeds[contender]} seed{'s' if seeds[contender] != 1 else ''})")
        ax.fill_between(frames, mean - std, mean + std, alpha=0.25)
    notes = [f"{r['level']}: {format_stat(r['speedup'], None)}× faster" if r["speedup"] is not None
             else f"{r['level']}: not reached by both" for r in table]  # fmt: skip
    if notes:
        ax.text(0.98, 0.04, "\n".join(notes), transform=ax.transAxes, ha="right", va="bottom", fontsize=7)
    ax.set_xlabel("agent steps"), ax.set_ylabel(key), ax.set_ylim(0, 1), ax.set_title(f"Fig. 3, {title}")
    ax.legend(fontsize="small", loc="upper left")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
