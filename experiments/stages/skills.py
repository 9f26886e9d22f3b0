"""Skill networks from configs and checkpoints, shared by the stages that use a skill.

A skill checkpoint is the ``latest.pt`` of ``train_skill_teacher`` (module ``"skill"``, a
teacher) or of ``distill_skill`` (module ``"student"``); the network sizes are read back from
the checkpoint's own config, so later stages need only the path.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import torch
from tensordict.nn import TensorDictModuleBase

from dexhier.config import dataclass_from, plain
from dexhier.modules import StudentConfig, StudentSkill, TeacherConfig, make_teacher_skill
from dexhier.training.checkpoint import load_checkpoint

SKILL_KINDS = ("teacher", "student")


def teacher_config(options: Mapping | None) -> TeacherConfig:
    opts = dict(plain(options) or {})
    opts.pop("init_std", None)  # the PPO actor's, not the network's
    return dataclass_from(TeacherConfig, opts)


def student_config(options: Mapping | None) -> StudentConfig:
    return dataclass_from(StudentConfig, options)  # its ``depth`` mapping becomes the DepthEncoderConfig


def build_skill(kind: str, options: Mapping | None) -> TensorDictModuleBase:
    """A fresh skill network of ``kind`` ("teacher" or "student") from its options."""
    cfg = skill_config_of({"kind": kind, "options": options})
    return make_teacher_skill(cfg) if kind == "teacher" else StudentSkill(cfg)


def skill_spec(kind: str, options: Mapping | None) -> dict:
    """What a checkpoint stores to rebuild its ``"skill"`` module: kind and network options."""
    if kind not in SKILL_KINDS:
        raise ValueError(f"skill kind={kind!r}; choose one of {SKILL_KINDS}")
    return {"kind": kind, "options": dict(plain(options) or {})}


def load_skill(checkpoint: str | None, *, device: torch.device, allow_untrained: bool = False,
               kind: str = "teacher", options: Mapping | None = None) -> tuple[TensorDictModuleBase, dict]:
    """A skill network and its spec, from any checkpoint that stores one (module ``"skill"``).

    Teacher (``train_skill_teacher``), student (``distill_skill``) and planner checkpoints all
    carry ``extra["skill_spec"]``.

    Args:
        checkpoint: path of the checkpoint, or None.
        device: where the network goes.
        allow_untrained: with no checkpoint, build a random ``kind`` skill from ``options``
            (smoke runs only) with a warning; otherwise a missing checkpoint raises.
    """
    if checkpoint is None:
        if not allow_untrained:
            raise ValueError(f"skill.checkpoint is required (a {kind} skill checkpoint); set it, or "
                             "skill.allow_untrained=true for a smoke run with a random skill")
        warnings.warn(f"skill.checkpoint=null: using an UNTRAINED random {kind} skill (smoke run only)", stacklevel=2)
        spec = skill_spec(kind, options)
        return build_skill(kind, options).to(device), spec
    state = load_checkpoint(checkpoint, map_location=device, extra=["skill_spec"], modules=["skill"],
                            producer="train_skill_teacher, distill_skill or train_planner")  # fmt: skip
    spec = state["extra"]["skill_spec"]
    skill = build_skill(spec["kind"], spec["options"]).to(device)
    skill.load_state_dict(state["modules"]["skill"])
    return skill, spec


def skill_config_of(spec: dict) -> TeacherConfig | StudentConfig:
    """The network config of the skill of ``spec`` (``{"kind", "options"}``)."""
    if spec["kind"] not in SKILL_KINDS:
        raise ValueError(f"skill kind={spec['kind']!r}; choose one of {SKILL_KINDS}")
    return teacher_config(spec["options"]) if spec["kind"] == "teacher" else student_config(spec["options"])


def history_steps_of(spec: dict) -> int:
    """Joint-history length the skill of ``spec`` reads (teacher 3, student 30 by default)."""
    return skill_config_of(spec).history_steps
