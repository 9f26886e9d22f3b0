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

from dexhier.modules import StudentConfig, StudentSkill, TeacherConfig, make_teacher_skill
from dexhier.modules.depth_encoder import DepthEncoderConfig
from dexhier.objectives.checkpoint import load_checkpoint
from dexhier.objectives.config_utils import dataclass_from, plain

SKILL_KINDS = ("teacher", "student")


def teacher_config(options: Mapping | None) -> TeacherConfig:
    opts = dict(plain(options) or {})
    opts.pop("init_std", None)  # the PPO actor's, not the network's
    return dataclass_from(TeacherConfig, opts)


def student_config(options: Mapping | None) -> StudentConfig:
    opts = dict(plain(options) or {})
    depth = dataclass_from(DepthEncoderConfig, opts.pop("depth", None))
    return dataclass_from(StudentConfig, opts, depth=depth)


def build_skill(kind: str, options: Mapping | None) -> TensorDictModuleBase:
    """A fresh skill network of ``kind`` ("teacher" or "student") from its options."""
    if kind == "teacher":
        return make_teacher_skill(teacher_config(options))
    if kind == "student":
        return StudentSkill(student_config(options))
    raise ValueError(f"skill kind={kind!r}; choose one of {SKILL_KINDS}")


def load_skill(kind: str, checkpoint: str | None, *, device: torch.device, allow_untrained: bool,
               options: Mapping | None = None) -> TensorDictModuleBase:
    """The frozen skill of a later stage.

    Args:
        kind: "teacher" (from ``train_skill_teacher``) or "student" (from ``distill_skill``).
        checkpoint: path of that stage's checkpoint, or None.
        device: where the network goes.
        allow_untrained: with no checkpoint, build a random skill (smoke runs) with a warning;
            otherwise a missing checkpoint raises.
        options: network sizes when no checkpoint is given.
    """
    if checkpoint is None:
        if not allow_untrained:
            raise ValueError(f"skill.checkpoint is required (a {kind} checkpoint); set it, or "
                             "skill.allow_untrained=true for a smoke run with a random skill")
        warnings.warn(f"skill.checkpoint=null: using an UNTRAINED random {kind} skill (smoke run only)", stacklevel=2)
        return build_skill(kind, options).to(device)
    state = load_checkpoint(checkpoint, map_location=device)
    model = state["config"]["model"]
    name, section = ("skill", "teacher") if kind == "teacher" else ("student", "student")
    if name not in state["modules"]:
        raise ValueError(f"{checkpoint} holds modules {sorted(state['modules'])}, not a {kind} skill "
                         f"({name!r}); check skill.kind")
    skill = build_skill(kind, model[section]).to(device)
    skill.load_state_dict(state["modules"][name])
    return skill
