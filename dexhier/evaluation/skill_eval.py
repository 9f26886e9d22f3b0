"""Rotation-skill evaluation: how fast a skill turns the object about each commanded axis, and
how long it holds it, per object (the pieces of :mod:`dexhier.evaluation.evaluate_skill`).

One env per (skill, object set) runs one deterministic episode per world, its first, from the
grasp cache with every world starting at step 0. The worlds cover every (axis, object variant)
pair ``episodes_per_variant`` times (:func:`world_axes`); each world's axis is commanded
through the reset TensorDict (``commanded_axis_id``). The env is not auto-reset: what a world
does after its first episode ends is left out.

Figures per (skill, axis, object), from :func:`skill_figures`:

- ``speed_clipped`` / ``speed``: mean of ω·k clipped to ±``angvel_clip`` (0.5 rad/s, as the
  rotation reward) / unclipped, over the held steps of all the group's worlds (rad/s); k is
  the commanded axis and ω the object's mean angular velocity over a control step, from its
  true orientation before and after the step (world frame). NaN where no step was held.
- ``ttf``: time to fall, the held steps of the first episode / the episode length T, averaged
  over the episodes: a drop in the n-th step gives (n − 1) / T, an episode truncated at its
  full length 1. A step is held if it is in the first episode, the object did not drop in it
  and the physics did not fault in it (a fault ends the episode too, as a failure).
- ``ttf_grasp``: time in the grasp, as ``ttf`` but ending at the first step after which the
  object sits more than ``grasp_sag`` (2 cm) below its height at the episode start. The env
  ends an episode only once the object is off the hand; HORA's ends it as soon as the object
  sinks below its grasp cache's height band (about this far below its grasps), so this is
  the hold that HORA's episodes measure, and ``ttf`` − ``ttf_grasp`` is the time spent
  sagging, on the palm or falling.
- ``rotate_reward``: the sum of ``("info", "rotate_reward")`` over an episode's held steps,
  averaged over the episodes.
- ``reward_out_of_grasp``: the share of the positive rotation reward (pooled over the group's
  episodes) earned in held steps after the grasp was lost (``ttf_grasp``'s end): what turning
  an object that sags or tumbles out of the hand pays, in [0, 1]. NaN where no held step
  earned any.
- ``torque``, ``work``, ``dof_acc``, ``dof_vel``, ``lin_vel``: per-step means over the first
  episodes, faulted steps left out (as ``dexhier.evaluation.episodes.episode_figures``).
- ``sim_faults``: faulted steps within the first episodes; ``episodes``: worlds in the group.

Beside the trained skills, the ``hold`` reference (:class:`dexhier.modules.HoldSkill`, zero
actions) gives the same figures for grasps left to themselves.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm.auto import tqdm

from dexhier import keys
from dexhier.config import updated
from dexhier.envs import RotationConfig
from dexhier.envs.objects import HELDOUT_OBJECTS, TRAIN_OBJECTS, make_object
from dexhier.envs.video import RolloutRecorder, VideoConfig, write_contact_sheet
from dexhier.evaluation.episodes import METRICS
from dexhier.modules import HoldSkill, SkillAsPolicy
from dexhier.rotations import quat_conjugate, quat_multiply, quat_to_axis_angle
from dexhier.stages.hierarchy import skill_primers
from dexhier.stages.skills import StudentSource, TeacherSource, history_steps_of, load_skill
from dexhier.training.env_factory import make_env
from dexhier.training.env_stack import EnvStackConfig, make_env_stack

AXIS_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")  # commanded axis ids 0..5
OBJECT_SETS = {"train": TRAIN_OBJECTS, "held-out": HELDOUT_OBJECTS}
SKILL_SLOTS = ("teacher", "student")
HOLD = "hold"  # the zero-action reference (``HoldSkill``)
FIGURES = ("speed_clipped", "speed", "ttf", "ttf_grasp", "rotate_reward", "reward_out_of_grasp", *METRICS,
           "sim_faults")
GRASP_SAG = 0.02  # m below the start height at which ttf_grasp counts the grasp as lost


@dataclass(frozen=True)
class Skill:
    """A skill under evaluation: its slot (teacher | student | hold), module, checkpoint spec
    (empty for ``hold``), the joint-history length it reads and whether it sees depth."""

    name: str
    module: TensorDictModuleBase
    spec: dict
    joint_history: int
    depth: bool


@dataclass(frozen=True)
class SkillVideoConfig:
    """The rendered rollout video of each skill per commanded axis (the first object set's first
    variant), ``skill_<skill>_<axis>.mp4`` (GIF without the ``video`` extra), and a still of
    them all, ``skill_<skill>_frames.png``."""

    enabled: bool = True
    """Write the videos (needs an OpenGL backend for MuJoCo's renderer, see ``dexhier.envs.video``)."""
    steps: int = 60
    """Frames: control steps from the episode start (at most the episode length)."""
    width: int = 480
    """Pixels of each frame, across."""
    height: int = 360
    """Pixels of each frame, down."""
    sheet_columns: int = 6
    """Frames per axis in ``skill_<skill>_frames.png``, a still of every axis's video (one row
    each, frames evenly spaced over it) for pages that cannot play video; 0: no still."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"video.steps must be >= 1, got {self.steps}")
        if self.sheet_columns < 0:
            raise ValueError(f"video.sheet_columns must be >= 0 (0: no still), got {self.sheet_columns}")


# -- figures ------------------------------------------------------------------------------------
def angular_velocity(quat: torch.Tensor, next_quat: torch.Tensor, dt: float) -> torch.Tensor:
    """World-frame mean angular velocity ``[..., 3]`` (rad/s) over a step of ``dt`` seconds that
    took the orientation ``quat`` to ``next_quat`` (wxyz; the shorter way round)."""
    return quat_to_axis_angle(quat_multiply(next_quat, quat_conjugate(quat))) / dt


def skill_figures(data: TensorDictBase, *, control_dt: float, angvel_clip: float,
                  grasp_sag: float = GRASP_SAG) -> dict[str, float]:
    """The figures of the module docstring over the worlds of a rollout ``data`` ``[N, T]``.

    ``data`` holds ``"object_pos"``, ``"object_quat"`` and ``"rot_axis"`` (each step's start)
    and, under ``"next"``, ``"object_pos"``, ``"object_quat"``, ``"done"``, ``"terminated"``
    and ``("info", name)`` for ``rotate_reward``, ``sim_faults`` and the energy metrics; T is
    the episode length.
    """
    if data.batch_dims != 2:
        raise ValueError(f"skill_figures needs a rollout of shape [worlds, steps], got {tuple(data.shape)}")
    nxt = data.get("next")
    omega = angular_velocity(data.get(keys.OBJECT_QUAT), nxt.get(keys.OBJECT_QUAT), control_dt)
    about = (omega * data.get(keys.ROT_AXIS)).sum(-1)  # ω·k [N, T]
    done = _per_step(nxt.get("done"))
    first = (done.cumsum(1) - done.long()) == 0  # no episode end before this step
    faults = _per_step(nxt.get(("info", "sim_faults"))) > 0
    kept = first & ~faults
    held = (kept & ~_per_step(nxt.get("terminated"))).float()
    start_z = data.get(keys.OBJECT_POS)[:, :1, 2]
    in_grasp = held * (nxt.get(keys.OBJECT_POS)[..., 2] >= start_z - grasp_sag).float().cumprod(1)
    steps = held.sum()  # 0 gives NaN speeds: nothing was held
    reward = _per_step(nxt.get(("info", "rotate_reward")))
    gain = reward.clamp_min(0.0)
    row = {"episodes": int(data.shape[0]),
           "speed_clipped": float((about.clamp(-angvel_clip, angvel_clip) * held).sum() / steps),
           "speed": float((about * held).sum() / steps),
           "ttf": float(held.sum(1).mean() / data.shape[1]),
           "ttf_grasp": float(in_grasp.sum(1).mean() / data.shape[1]),
           "rotate_reward": float((reward * held).sum(1).mean()),
           "reward_out_of_grasp": _share((gain * (held - in_grasp)).sum(), (gain * held).sum())}  # fmt: skip
    w = kept.float()
    row.update({m: float((_per_step(nxt.get(("info", m))) * w).sum() / w.sum().clamp_min(1)) for m in METRICS})
    row["sim_faults"] = int((faults & first).sum())
    return row


def _share(part: torch.Tensor, total: torch.Tensor) -> float:
    return float(part / total) if float(total) != 0.0 else math.nan


def _per_step(x: torch.Tensor) -> torch.Tensor:
    """``[N, T]`` from a rollout entry ``[N, T]`` or ``[N, T, 1]``."""
    return x.squeeze(-1) if x.dim() == 3 else x


# -- what runs ------------------------------------------------------------------------------------
def object_sets(sets: Sequence[str], objects: Sequence[str] | None) -> dict[str, tuple[str, ...]]:
    """The chosen object sets (``OBJECT_SETS`` names), each kept to ``objects`` when given."""
    unknown = sorted(set(sets) - set(OBJECT_SETS))
    if unknown or not sets:
        raise ValueError(f"object_sets={list(sets)}; choose one or more of {list(OBJECT_SETS)}")
    chosen = {s: tuple(o for o in OBJECT_SETS[s] if objects is None or o in objects) for s in sets}
    if objects is not None:
        stray = sorted(set(objects) - {o for names in chosen.values() for o in names})
        if stray:
            raise ValueError(f"objects {stray} are in none of the object sets {list(sets)}: "
                             f"{ {s: list(OBJECT_SETS[s]) for s in sets} }")
    empty = [s for s, names in chosen.items() if not names]
    if empty:
        raise ValueError(f"objects={list(objects)} keeps no object of the set(s) {empty}; add one of "
                         f"{ {s: list(OBJECT_SETS[s]) for s in empty} } or drop the set from object_sets")
    return chosen


def num_variants(objects: Sequence[str]) -> int:
    """(object, scale) variants a scene of ``objects`` has: one per listed scale."""
    return sum(len(make_object(name).scales) for name in objects)


def world_axes(axes: Sequence[int], variants: int, episodes_per_variant: int) -> torch.Tensor:
    """The commanded axis id of each world, ``[len(axes) · variants · episodes_per_variant]``.

    Worlds take the variants round-robin (``BatchedSim``: world i has variant i mod V), so the
    axis of world i is ``axes[(i // V) mod len(axes)]``: every (axis, variant) pair gets
    ``episodes_per_variant`` worlds.
    """
    if not axes or any(a not in range(len(AXIS_NAMES)) for a in axes) or len(set(axes)) != len(axes):
        raise ValueError(f"axes={list(axes)}; give distinct axis ids in 0..5 ({', '.join(AXIS_NAMES)})")
    if variants < 1 or episodes_per_variant < 1:
        raise ValueError(f"variants and episodes_per_variant must be >= 1, got {variants}, {episodes_per_variant}")
    n = len(axes) * variants * episodes_per_variant
    slot = (torch.arange(n) // variants) % len(axes)
    return torch.tensor(list(axes), dtype=torch.long)[slot]


def load_skills(slots: Mapping[str, TeacherSource | StudentSource], *, device: torch.device,
                hold: bool = False) -> list[Skill]:
    """The skills of the ``teacher`` / ``student`` sections: a null checkpoint skips the slot, or
    with ``allow_untrained`` gives an untrained random skill (smoke runs). ``hold`` adds the
    zero-action reference last."""
    skills = []
    for name in SKILL_SLOTS:
        slot = slots[name]
        if slot.checkpoint is None and not slot.allow_untrained:
            continue
        module, spec = load_skill(slot.checkpoint, device=device, allow_untrained=slot.allow_untrained, kind=name,
                                  options=slot.options, option=f"{name}.checkpoint")  # fmt: skip
        if spec["kind"] != name:
            raise ValueError(f"{name}.checkpoint={slot.checkpoint} holds a {spec['kind']} skill; "
                             f"pass it as {spec['kind']}.checkpoint")
        skills.append(Skill(name, module.eval(), spec, joint_history=history_steps_of(spec), depth=name == "student"))
    if hold:
        skills.append(Skill(HOLD, HoldSkill().to(device), {}, joint_history=1, depth=False))
    if not skills:
        raise ValueError("no skill to evaluate: set teacher.checkpoint and/or student.checkpoint, or hold=true "
                         "(or <skill>.allow_untrained=true for a smoke run)")
    return skills


def skill_env(env: RotationConfig, skill: Skill, objects: Sequence[str], num_worlds: int, *,
              device: torch.device, seed: int):
    """The rotation env of ``env`` for ``skill`` on ``objects`` with ``num_worlds`` worlds: depth
    for the student, the skill's joint history and primers (as its training stage builds them)."""
    opts = {"num_worlds": num_worlds, "depth": skill.depth, "scene": {"objects": list(objects)}}
    base = make_env(updated(env, opts), device=str(device), seed=seed)
    stack = EnvStackConfig(joint_history=skill.joint_history)
    return make_env_stack(base, stack, extra=skill_primers(skill.module))


_ROOT_KEYS = (keys.OBJECT_POS, keys.OBJECT_QUAT, keys.ROT_AXIS)
_NEXT_KEYS = (keys.OBJECT_POS, keys.OBJECT_QUAT, keys.DONE, keys.TERMINATED, *(keys.info_key(k) for k in ("rotate_reward", "sim_faults", *METRICS)))


@torch.no_grad()
def run_skill(env, skill: Skill, axis_ids: torch.Tensor, *, steps: int,
              recorders: Sequence[RolloutRecorder] = (), video_steps: int = 0, progress: bool = False) -> TensorDictBase:
    """One deterministic episode of ``steps`` steps per world, world i commanded ``axis_ids[i]``;
    returns the figures' inputs ``[N, T]``. Each of ``recorders`` renders its world for the first
    ``video_steps`` steps (frame t: the state the skill acts on at step t)."""
    policy = SkillAsPolicy(skill.module)
    axis_ids = axis_ids.to(env.device)
    td = env.reset(TensorDict({keys.COMMANDED_AXIS_ID: axis_ids}, batch_size=env.batch_size, device=env.device))
    if not torch.equal(td.get(keys.ROT_AXIS_ID), axis_ids):
        raise RuntimeError("the env did not take the commanded axes (commanded_axis_id did not reach it)")
    records = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in tqdm(range(steps), desc=f"{skill.name} rollout", disable=not progress):
            td = policy(td)
            if t < video_steps:
                for recorder in recorders:
                    recorder.record(td)
            td = env.step(td)
            record = td.select(*_ROOT_KEYS).clone()
            record.set("next", td.get("next").select(*_NEXT_KEYS).clone())
            records.append(record)
            td = step_mdp(td)
    return torch.stack(records, dim=1).cpu()


def evaluate_skill_set(env: RotationConfig, skill: Skill, set_name: str, objects: Sequence[str], *,
                       axes: Sequence[int], episodes_per_variant: int, device: torch.device, seed: int,
                       video: SkillVideoConfig | None = None, video_dir: Path | None = None,
                       progress: bool = False) -> tuple[list[dict], list[Path]]:
    """The rows of ``skill`` on one object set (one per axis × object) and, with ``video``, the
    paths of its per-axis videos in ``video_dir``; the episodes last ``env.episode_length`` steps."""
    variants = num_variants(objects)
    axis_ids = world_axes(axes, variants, episodes_per_variant)
    stack = skill_env(env, skill, objects, len(axis_ids), device=device, seed=seed)
    stack.set_seed(seed)
    recorders: list[RolloutRecorder] = []
    try:
        base = stack.base_env
        if base.scene.num_variants != variants:
            raise RuntimeError(f"the scene has {base.scene.num_variants} variants, the world layout {variants}")
        steps = base.config.episode_length
        if video is not None and video.enabled:
            config = VideoConfig(width=video.width, height=video.height, overlays=("axis", "text"))
            # the first variant's first world per axis
            recorders = [RolloutRecorder(stack, world=int(a) * variants, config=config) for a in range(len(axes))]
        data = run_skill(stack, skill, axis_ids, steps=steps, recorders=recorders,
                         video_steps=min(video.steps, steps) if recorders else 0, progress=progress)  # fmt: skip
        world_object = [base.scene.variants[v].object_name for v in base.sim.variant_ids.tolist()]
        rows = []
        for axis in axes:
            for name in objects:
                worlds = [i for i, (a, o) in enumerate(zip(axis_ids.tolist(), world_object, strict=True))
                          if a == axis and o == name]
                figures = skill_figures(data[torch.tensor(worlds)], control_dt=base.control_dt,
                                        angvel_clip=base.config.angvel_clip)  # fmt: skip
                rows.append({"skill": skill.name, "split": set_name, "axis": AXIS_NAMES[axis], "object": name,
                             **figures})
        paths = [rec.write(Path(video_dir) / f"skill_{skill.name}_{AXIS_NAMES[a]}.mp4")
                 for rec, a in zip(recorders, axes, strict=True)] if recorders else []
        if recorders and video.sheet_columns:
            paths.append(write_contact_sheet([rec.frames for rec in recorders],
                                             Path(video_dir) / f"skill_{skill.name}_frames.png",
                                             columns=video.sheet_columns))
        return rows, paths
    finally:
        for recorder in recorders:
            recorder.close()
        stack.close()


# -- outputs ------------------------------------------------------------------------------------
def write_skill_csv(rows: list[dict], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values) if values else math.nan


def write_skill_markdown(rows: list[dict], path: Path) -> Path:
    """Axes × objects per skill and set, cells ``clipped speed (rad/s) / TTF / time in the
    grasp``; a mean row per set (over its objects) and a mean column (over the axes)."""
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    cell = {(r["skill"], r["split"], r["object"], r["axis"]): r for r in rows}
    head = ["skill", "set", "object", *axes, "mean"]
    lines = ["Cells: speed about the commanded axis k, ω·k clipped as in the rotation reward (rad/s) / "
             "time-to-fall fraction / time-in-grasp fraction (before the object sinks "
             f"{100 * GRASP_SAG:g} cm below its start).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]  # fmt: skip
    shown = (("speed_clipped", ".3f"), ("ttf", ".2f"), ("ttf_grasp", ".2f"))

    def fmt(group: list[dict]) -> str:
        return " / ".join(f"{_mean([r[k] for r in group]):{f}}" for k, f in shown)

    for skill, split in dict.fromkeys((r["skill"], r["split"]) for r in rows):
        objects = list(dict.fromkeys(r["object"] for r in rows if (r["skill"], r["split"]) == (skill, split)))
        for name in [*objects, None]:  # None: the set's mean over its objects
            per_axis = [[cell[skill, split, o, a] for o in ([name] if name else objects)] for a in axes]
            cells = [fmt(p) for p in per_axis] + [fmt([x for p in per_axis for x in p])]
            lines.append("| " + " | ".join([skill, split, name or f"**{split} mean**", *cells]) + " |")
    path.write_text("\n".join(lines) + "\n")
    return path


def plot_skill_speeds(plt, rows: list[dict], path: Path) -> Path:
    """Per-axis bars of the clipped speed (mean over a set's objects), one panel per skill,
    one bar per object set."""
    skills = list(dict.fromkeys(r["skill"] for r in rows))
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    sets = list(dict.fromkeys(r["split"] for r in rows))
    fig, panels = plt.subplots(1, len(skills), figsize=(4.2 * len(skills), 3.2), squeeze=False, sharey=True)
    width = 0.8 / len(sets)
    for ax, skill in zip(panels[0], skills, strict=True):
        for j, split in enumerate(sets):
            speeds = [_mean([r["speed_clipped"] for r in rows if (r["skill"], r["split"], r["axis"]) == (skill, split, a)])
                      for a in axes]  # fmt: skip
            xs = [i + (j - (len(sets) - 1) / 2) * width for i in range(len(axes))]
            ax.bar(xs, speeds, width=width, label=split)
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_xticks(range(len(axes)), axes)
        ax.set_title(skill), ax.set_xlabel("commanded axis")
        ax.legend(fontsize="small")
    panels[0][0].set_ylabel("clipped speed about the axis (rad/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
