"""Training in legs: one command trains a stage of record a little further, from where it stands.

Where GPU time comes in short sessions, each stage of record (``checkpoints/<stage>/`` in the
repository) trains in *legs* of a few minutes. A leg resumes the stage's run from the newest of
the committed record and a work folder (where an earlier leg may have left a newer checkpoint),
trains for a wall-clock budget with the stage's ``full`` preset, and writes the record files:

- ``latest.pt``: the resumable checkpoint (what later stages and users load by name);
- ``curve.csv`` and ``curve.png``: every logged iteration, and the stage's key figures over frames;
- ``config.yaml``: the run's resolved config;
- ``summary.json``: frames, iterations, the key figures of the last logged rows, whether they
  have plateaued (the stop-early rule of the stage), and one entry per leg (frames, minutes,
  frames/s, card, git revision, date).

Usage (from the repository root)::

    python -m dexhier.training.legs skill_teacher --minutes 8
    python -m dexhier.training.legs skill_teacher --minutes 8 --work /root/runs/skill_teacher \\
        --export "$OUT/skill_teacher"          # work outside the tree, copy the record files out
    python -m dexhier.training.legs skill_teacher --minutes 8 --limit-minutes 9.5   # killed at 10 min

On a machine that kills a command after a fixed time, ``--limit-minutes`` bounds the whole leg:
start-up (the first kernel compiles of a fresh machine take minutes) counts against it, and
training stops in time to write the checkpoint and the record.

The stages (``LEG_STAGES``) are the campaign's, named by their record folders: ``skill_teacher``,
``skill_student``, ``planner``, ``estimator``, ``baseline`` and ``baseline_estimator``; each
reads the records it builds on (the student the teacher, the planner the student, ...).

Extra hydra overrides after ``--`` go to the stage script; they must be the same on every leg
(a resumed run refuses changed hyperparameters).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from dexhier.training.checkpoint import LATEST, git_revision, load_checkpoint, record_dir


@dataclass(frozen=True)
class LegStage:
    """A stage that trains in legs.

    Args:
        script: its entry point under ``experiments/``.
        key_figures: curve columns that show whether it learns (plotted and summarised).
        plateau_keys: the figures of the stop-early rule: the stage has plateaued when none of
            them improved over the last ``plateau_frames`` frames.
        plateau_frames: the stop-early window (frames).
        lower_is_better: those of ``plateau_keys`` that improve by falling (losses, errors).
        overrides: hydra overrides every leg passes beyond the ``full`` preset (which already
            reads the stage's inputs of record by name).
    """

    script: str
    key_figures: tuple[str, ...]
    plateau_keys: tuple[str, ...]
    plateau_frames: int
    lower_is_better: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()


ENERGY = ("info/torque", "info/work")
TASK = ("episode_success", "episode_length", "reward", *ENERGY)

POSE_ERRORS = ("rollout_pos_err_cm", "rollout_rot_err_rad")
ESTIMATOR_LEGS = LegStage(
    "train_estimator.py", key_figures=(*POSE_ERRORS, "loss_pose", "episode_success", "frames_per_s"),
    plateau_keys=POSE_ERRORS, plateau_frames=50_000_000, lower_is_better=POSE_ERRORS)

# The stages of the campaign, named by their record folders; the stop-early rules are the
# campaign's: success (or the rotation figures) not improved over the window, or the losses flat.
LEG_STAGES: dict[str, LegStage] = {
    "skill_teacher": LegStage(
        "train_skill_teacher.py",
        key_figures=("info/rotate_reward", "episode_length", "reward", "info/pose_penalty", "info/work_penalty",
                     "lr", "frames_per_s"),
        plateau_keys=("info/rotate_reward", "episode_length"), plateau_frames=200_000_000),
    "skill_student": LegStage(
        "distill_skill.py",
        key_figures=("loss_latent", "loss_action", "info/rotate_reward", "episode_length", "frames_per_s"),
        plateau_keys=("loss_latent", "loss_action"), plateau_frames=50_000_000,
        lower_is_better=("loss_latent", "loss_action")),
    "planner": LegStage(
        "train_planner.py", key_figures=(*TASK, "lr", "frames_per_s"),
        plateau_keys=("episode_success",), plateau_frames=200_000_000),
    "estimator": ESTIMATOR_LEGS,
    "baseline": LegStage(
        "train_baseline.py", key_figures=(*TASK, "lr", "frames_per_s"),
        plateau_keys=("episode_success",), plateau_frames=300_000_000),
    "baseline_estimator": dataclasses.replace(
        ESTIMATOR_LEGS, overrides=("planner_checkpoint=null", "baseline_checkpoint=baseline", "skill.autocast=null")),
}

FILES = (LATEST, "curve.csv", "config.yaml", "summary.json")
SMOOTH_ROWS = 10  # rows averaged for the summary's "last" figures and the plateau test
FINISH_S = 45  # of a leg's hard limit, kept for the final checkpoint, the record files and the exit


def _iteration(folder: Path) -> int:
    path = folder / LATEST
    return int(load_checkpoint(path)["iteration"]) if path.exists() else -1


def seed_work(record: Path, work: Path) -> None:
    """Copies the record into ``work`` unless ``work`` already holds a run at least as far."""
    if work.resolve() == record.resolve() or _iteration(record) <= _iteration(work):
        return
    work.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        if (record / name).exists():
            shutil.copy2(record / name, work / name)


def smoothed(curve: list[dict], key: str, rows: int = SMOOTH_ROWS) -> list[float]:
    """Trailing mean of ``key`` over ``rows`` logged rows (rows without it are skipped)."""
    vals = [float(r[key]) for r in curve if r.get(key) is not None]
    return [sum(vals[max(0, i - rows + 1):i + 1]) / len(vals[max(0, i - rows + 1):i + 1]) for i in range(len(vals))]


def plateaued(curve: list[dict], keys: tuple[str, ...], window_frames: int, *,
              lower_is_better: tuple[str, ...] = ()) -> dict:
    """Whether none of ``keys`` (smoothed) beat, within the last ``window_frames`` frames, its best
    before that window (the highest, or the lowest for ``lower_is_better``). ``None`` while the run
    is shorter than the window."""
    if not curve or curve[-1]["frames"] - curve[0]["frames"] < window_frames:
        return {"plateaued": None, "window_frames": window_frames}
    cut = curve[-1]["frames"] - window_frames
    improved = {}
    for key in keys:
        rows = [r for r in curve if r.get(key) is not None]
        sign = -1.0 if key in lower_is_better else 1.0
        vals = [sign * v for v in smoothed(rows, key)]
        before = [v for r, v in zip(rows, vals, strict=True) if r["frames"] <= cut]
        after = [v for r, v in zip(rows, vals, strict=True) if r["frames"] > cut]
        improved[key] = bool(before and after and max(after) > max(before))
    return {"plateaued": not any(improved.values()), "improved": improved, "window_frames": window_frames}


def plot_curve(curve: list[dict], keys: tuple[str, ...], path: Path, legs: list[dict]) -> None:
    """Key figures over frames (raw and smoothed), with the leg boundaries dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = tuple(k for k in keys if any(r.get(k) is not None for r in curve))
    cols = 3
    rows = max(1, -(-len(keys) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=False):
        pts = [r for r in curve if r.get(key) is not None]
        x = [r["frames"] / 1e6 for r in pts]
        ax.plot(x, [r[key] for r in pts], lw=0.6, alpha=0.35, color="tab:blue")
        ax.plot(x, smoothed(pts, key), lw=1.4, color="tab:blue")
        for leg in legs[:-1]:
            ax.axvline(leg["frames_end"] / 1e6, color="grey", lw=0.6, ls="--")
        ax.set_title(key, fontsize=9)
        ax.set_xlabel("frames (M)", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _card() -> str:
    return torch.cuda.get_device_name() if torch.cuda.is_available() else "cpu"


def write_record(stage: str, work: Path, legs: list[dict]) -> dict:
    """``summary.json`` and ``curve.png`` in ``work`` from its checkpoint and the legs so far."""
    spec = LEG_STAGES[stage]
    state = load_checkpoint(work / LATEST)
    curve = state.get("curve", [])
    last = {k: smoothed(curve, k)[-1] for k in spec.key_figures if smoothed(curve, k)}
    summary = {"stage": stage, "frames": int(state["frames"]), "iterations": int(state["iteration"]),
               "git": state["git"], "card": legs[-1]["card"] if legs else _card(),
               f"last (mean of {SMOOTH_ROWS} logged rows)": last,
               "stop_early": plateaued(curve, spec.plateau_keys, spec.plateau_frames,
                                       lower_is_better=spec.lower_is_better), "legs": legs}
    (work / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if curve:
        plot_curve(curve, spec.key_figures, work / "curve.png", legs)
    return summary


def run_leg(stage: str, *, minutes: float, record: Path, work: Path, preset: str = "full",
            limit_minutes: float | None = None, overrides: tuple[str, ...] = ()) -> dict:
    """Trains ``stage`` for one leg of ``minutes`` and writes its record files in ``work``.

    ``limit_minutes`` bounds the whole leg (start-up and the first kernel compiles included):
    training stops ``FINISH_S`` before it, whatever ``minutes`` says, so a leg under an outside
    time limit still writes its checkpoint and record."""
    if stage not in LEG_STAGES:
        raise ValueError(f"stage={stage!r} does not train in legs; choose one of {sorted(LEG_STAGES)}")
    if limit_minutes is not None and 60 * limit_minutes <= 2 * FINISH_S:
        raise ValueError(f"limit_minutes={limit_minutes} leaves no time to train: the leg keeps {FINISH_S} s of it "
                         "for its final checkpoint and record; give more than "
                         f"{2 * FINISH_S / 60:.1f} minutes, or none")
    t0, wall_start = time.perf_counter(), time.time()
    spec = LEG_STAGES[stage]
    seed_work(record, work)
    old = json.loads((work / "summary.json").read_text()) if (work / "summary.json").exists() else {}
    legs = list(old.get("legs", []))
    frames_start = int(load_checkpoint(work / LATEST)["frames"]) if (work / LATEST).exists() else 0
    script = Path(__file__).resolve().parents[2] / "experiments" / spec.script
    cmd = [sys.executable, str(script), f"preset={preset}", f"out_dir={work}", "resume=auto",
           f"max_minutes={minutes}", "logger=csv", "progress=false", *spec.overrides, *overrides]
    if limit_minutes is not None:
        cmd.append(f"stop_by={wall_start + 60 * limit_minutes - FINISH_S:.0f}")
    print("[dexhier] leg:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - t0
    frames_end = int(load_checkpoint(work / LATEST)["frames"])
    legs.append({"date": datetime.date.today().isoformat(), "card": _card(), "git": git_revision(),
                 "frames_start": frames_start, "frames_end": frames_end, "wall_minutes": round(wall / 60, 2),
                 "frames_per_s": round((frames_end - frames_start) / max(wall, 1e-9))})
    return write_record(stage, work, legs)


def export(work: Path, dest: Path) -> None:
    """Copies the record files (and ``curve.png``) from ``work`` to ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in (*FILES, "curve.png"):
        if (work / name).exists() and (work / name).resolve() != (dest / name).resolve():
            shutil.copy2(work / name, dest / name)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("stage", choices=sorted(LEG_STAGES))
    p.add_argument("--minutes", type=float, required=True, help="training budget of this leg (wall clock)")
    p.add_argument("--work", type=Path, default=None, help="run folder (default: the record folder itself)")
    p.add_argument("--limit-minutes", type=float, default=None,
                   help="hard wall-clock limit of the whole leg, start-up included (training stops in time to "
                        "checkpoint); for a machine that kills commands after a fixed time")
    p.add_argument("--export", type=Path, default=None, help="also copy the record files here")
    p.add_argument("--preset", default="full")
    p.add_argument("overrides", nargs="*", help="hydra overrides for the stage script (after --)")
    args = p.parse_intermixed_args(argv)
    record = record_dir(args.stage)
    work = args.work or record
    summary = run_leg(args.stage, minutes=args.minutes, record=record, work=work, preset=args.preset,
                      limit_minutes=args.limit_minutes, overrides=tuple(args.overrides))
    if work.resolve() != record.resolve():
        export(work, record)
    if args.export is not None:
        export(work, args.export)
    leg = summary["legs"][-1]
    print(f"[dexhier] {args.stage}: {leg['frames_start']:,} -> {leg['frames_end']:,} frames in "
          f"{leg['wall_minutes']} min on {leg['card']}; last: "
          + ", ".join(f"{k}={v:.4g}" for k, v in summary[f"last (mean of {SMOOTH_ROWS} logged rows)"].items())
          + f"; stop_early={summary['stop_early']['plateaued']}")


if __name__ == "__main__":
    main()
