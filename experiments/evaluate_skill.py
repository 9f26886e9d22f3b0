"""Evaluate trained rotation skills (the privileged teacher and/or the depth student) per
commanded axis and per object.

For each skill, each commanded axis (±x, ±y, ±z) and each object of the training set
(``TRAIN_OBJECTS``) and the held-out set (``HELDOUT_OBJECTS``): one deterministic episode per
world (``episode_length`` steps, 400 by default) from the grasp cache, no staggering, HORA's
evaluation joint noise (``env.joint_noise``, 0.005 rad), the axis commanded through the reset
TensorDict, every (axis, object variant) pair run ``episodes_per_variant`` times. Measured per
(skill, axis, object), see ``stages.skill_eval``: the mean speed about the commanded axis
clipped to ±0.5 rad/s and unclipped, the time-to-fall fraction (TTF), the episode rotation
reward, the energy figures (torque, work, dof_acc, dof_vel, lin_vel) and the sim faults.

Writes under ``out_dir``: ``skill.csv`` (one row per skill × axis × object, with the set in
``split``), ``skill.md`` (axes × objects per skill and set, speed / TTF, with the set means),
``skill.png`` (clipped speed per axis, training vs held-out, a panel per skill) and
``skill_<skill>_<axis>.mp4`` (one rendered rollout per axis of the first object set's first
variant, the commanded axis drawn through the object; GIF without the ``video`` extra).

    python experiments/evaluate_skill.py                  # smoke: random teacher and student, CPU
    python experiments/evaluate_skill.py preset=full      # the teacher and student of record, GPU
    python experiments/evaluate_skill.py preset=full student.checkpoint=null \\
        teacher.checkpoint=runs/train_skill_teacher/seed0/latest.pt   # one teacher run alone

A checkpoint is a path, a run folder or the name of a checkpoint of record ("teacher",
"student"); a null checkpoint skips that skill unless ``<skill>.allow_untrained`` is set.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from stages.plots import pyplot
from stages.runner import check_device, quiet_warp
from stages.skill_eval import (
    SkillVideoConfig,
    evaluate_skill_set,
    load_skills,
    object_sets,
    plot_skill_speeds,
    write_skill_csv,
    write_skill_markdown,
)

from dexhier.config import dataclass_from, plain


@hydra.main(config_path="configs/evaluate_skill", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    quiet_warp()
    device, out = check_device(str(cfg.device)), Path(cfg.out_dir)
    torch.manual_seed(int(cfg.seed))
    video = dataclass_from(SkillVideoConfig, cfg.video)
    sets = object_sets(list(cfg.object_sets), None if cfg.objects is None else list(cfg.objects))
    axes = [int(a) for a in cfg.axes]
    skills = load_skills({name: plain(cfg[name]) for name in ("teacher", "student")}, device=device)
    plt = pyplot(str(cfg.plots).lower())
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for skill in skills:
        for i, (set_name, objects) in enumerate(sets.items()):
            set_rows, videos = evaluate_skill_set(
                plain(cfg.env), skill, set_name, objects, axes=axes, episodes_per_variant=int(cfg.episodes_per_variant),
                device=device, seed=int(cfg.seed), video=video if i == 0 else None, video_dir=out,
                progress=bool(cfg.progress))  # fmt: skip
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


if __name__ == "__main__":
    main()
