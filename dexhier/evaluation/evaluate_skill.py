"""``evaluate_skill``: trained rotation skills (the privileged teacher and/or the depth student)
per commanded axis and per object.

For each skill, each commanded axis (±x, ±y, ±z) and each object of the training set
(``TRAIN_OBJECTS``) and the held-out set (``HELDOUT_OBJECTS``): one deterministic episode per
world (``episode_length`` steps) from the grasp cache, no staggering, HORA's evaluation joint
noise (``env.joint_noise``), the axis commanded through the reset TensorDict, every (axis,
object variant) pair run ``episodes_per_variant`` times. Measured per (skill, axis, object),
see :mod:`dexhier.evaluation.skill_eval`: the mean speed about the commanded axis clipped to
±0.5 rad/s and unclipped, the time-to-fall fraction (TTF), the episode rotation reward, the
energy figures (torque, work, dof_acc, dof_vel, lin_vel) and the sim faults.

Writes under ``out_dir``: ``skill.csv`` (one row per skill × axis × object, with the set in
``split``), ``skill.md`` (axes × objects per skill and set, speed / TTF, with the set means),
``skill.png`` (clipped speed per axis, training vs held-out, a panel per skill) and
``skill_<skill>_<axis>.mp4`` (one rendered rollout per axis of the first object set's first
variant, the commanded axis drawn through the object; GIF without the ``video`` extra) and
``skill_<skill>_frames.png`` (a still of those videos: a row of frames per axis).

A checkpoint is a path, a run folder or the name of a checkpoint of record ("teacher",
"student"); a null checkpoint skips that skill unless ``<skill>.allow_untrained`` is set.
``hold=true`` adds the zero-action reference ``hold`` to the table: the grasps left to
themselves, which a skill's time-to-fall should beat.
Config: :class:`EvaluateSkillConfig`, registered with hydra as ``evaluate_skill_defaults``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from dexhier.envs import RotationConfig
from dexhier.evaluation.plots import pyplot
from dexhier.evaluation.skill_eval import (
    AXIS_NAMES,
    OBJECT_SETS,
    SkillVideoConfig,
    evaluate_skill_set,
    load_skills,
    object_sets,
    plot_skill_speeds,
    write_skill_csv,
    write_skill_markdown,
)
from dexhier.stages.config import default_of, env_section, from_hydra, register
from dexhier.stages.runner import check_device, quiet_warp
from dexhier.stages.skills import StudentSource, TeacherSource

SET_BY_EVALUATION = {"num_worlds": "episodes_per_variant= (worlds: axes x variants x episodes_per_variant)",
                     "depth": "the skill (on for the student)",
                     "scene.objects": "object_sets= and objects="}  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class EvaluateSkillConfig:
    """``evaluate_skill``'s keys."""

    stage: str = "evaluate_skill"
    """The script's name (names the default ``out_dir``)."""
    seed: int = 0
    """Seed of the envs."""
    device: str = "cpu"
    """Where the envs and the networks run."""
    out_dir: str = "runs/${stage}"
    """Where the tables, the plot and the videos go."""
    progress: bool = True
    """tqdm bars over the rollouts."""
    plots: str | bool = "auto"
    """``skill.png``: "auto" (if matplotlib is installed), true or false."""
    episode_length: int = default_of(RotationConfig, "episode_length")
    """Control steps per episode (``env.episode_length`` follows it)."""
    episodes_per_variant: int = 4
    """Episodes per (axis, object variant): worlds = axes × variants × this."""
    axes: tuple[int, ...] = tuple(range(len(AXIS_NAMES)))
    """Commanded axes: 0..5 = +x, -x, +y, -y, +z, -z."""
    object_sets: tuple[str, ...] = tuple(OBJECT_SETS)
    """Object sets (``dexhier.envs.objects`` TRAIN_OBJECTS / HELDOUT_OBJECTS)."""
    objects: tuple[str, ...] | None = None
    """None: every object of each set; a list keeps only those."""
    teacher: TeacherSource = field(default_factory=TeacherSource)
    """The teacher: a ``train_skill_teacher`` checkpoint (null skips it, unless ``allow_untrained``)."""
    student: StudentSource = field(default_factory=StudentSource)
    """The student: a ``distill_skill`` checkpoint (null skips it, unless ``allow_untrained``)."""
    hold: bool = False
    """Also run the zero-action reference ``hold`` (the grasp's joint targets kept, no skill):
    how long the grasps hold on their own, the bar for a skill's time-to-fall."""
    video: SkillVideoConfig = field(default_factory=SkillVideoConfig)
    """The rendered videos, one per skill and axis."""
    env: RotationConfig = env_section(RotationConfig, **SET_BY_EVALUATION)
    """The rotation env."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "plots", str(self.plots).lower())
        if self.plots not in ("auto", "true", "false"):
            raise ValueError(f"plots={self.plots!r}; choose auto, true or false")


register("evaluate_skill", EvaluateSkillConfig)


def run_evaluate_skill(composed: Any) -> Path:
    """Run ``evaluate_skill`` from its composed hydra config; returns the output folder."""
    quiet_warp()
    cfg = from_hydra(EvaluateSkillConfig, composed)
    device, out = check_device(cfg.device), Path(cfg.out_dir)
    torch.manual_seed(cfg.seed)
    sets = object_sets(list(cfg.object_sets), None if cfg.objects is None else list(cfg.objects))
    skills = load_skills({"teacher": cfg.teacher, "student": cfg.student}, device=device, hold=cfg.hold)
    plt = pyplot(cfg.plots)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for skill in skills:
        for i, (set_name, objects) in enumerate(sets.items()):
            set_rows, videos = evaluate_skill_set(
                cfg.env, skill, set_name, objects, axes=list(cfg.axes), episodes_per_variant=cfg.episodes_per_variant,
                device=device, seed=cfg.seed, video=cfg.video if i == 0 else None, video_dir=out,
                progress=cfg.progress)  # fmt: skip
            rows += set_rows
            for path in videos:
                print(f"[dexhier] evaluate_skill: {path}")
    write_skill_csv(rows, out / "skill.csv")
    print(write_skill_markdown(rows, out / "skill.md").read_text())
    if plt is None:
        warnings.warn("plots are off (or matplotlib is missing): no skill.png", stacklevel=2)
    else:
        plot_skill_speeds(plt, rows, out / "skill.png")
    print(f"[dexhier] evaluate_skill: results in {out}")
    return out
