"""Skill networks from configs and checkpoints, shared by the stages that use a skill.

A skill checkpoint is the ``latest.pt`` of ``train_skill_teacher`` (a teacher) or of
``distill_skill`` (a student), or a planner's, which carries its skill; each stores its skill
as module ``"skill"`` with ``extra["skill_spec"]`` (kind and network options), so later stages
need only the path. :class:`SkillConfig` is the ``skill`` section of the stages that run a
frozen skill; :class:`TeacherSource` / :class:`StudentSource` are the sections of a skill of a
fixed kind.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase

from dexhier.config import dataclass_from, plain
from dexhier.modules import StudentConfig, StudentSkill, TeacherConfig, make_teacher_skill
from dexhier.training.checkpoint import load_checkpoint

SKILL_KINDS = ("teacher", "student")
SKILL_CONFIGS = {"teacher": TeacherConfig, "student": StudentConfig}
AUTOCAST_DTYPES = {"bf16": torch.bfloat16, "fp16": torch.float16}


@dataclass(frozen=True, kw_only=True)
class SkillConfig:
    """A frozen skill: from a checkpoint, or untrained (smoke runs) of a kind and options."""

    checkpoint: str | None = None
    """A skill checkpoint: a path, a run folder or a record name ("teacher", "student")."""
    allow_untrained: bool = False
    """Smoke runs only: with no checkpoint, a random skill of ``kind`` and ``options``."""
    kind: str = "student"
    """Kind of the untrained skill: "teacher" or "student"."""
    options: dict[str, Any] = field(default_factory=dict)
    """Network options of the untrained skill: ``TeacherConfig`` or ``StudentConfig`` fields
    (a free mapping, so add keys with ``+``: ``+skill.options.latent_dim=4``)."""
    autocast: str | None = None
    """"bf16" or "fp16": the frozen skill's arithmetic in that precision (CUDA rollouts); None:
    float32."""

    def __post_init__(self) -> None:
        if self.kind not in SKILL_KINDS:
            raise ValueError(f"skill.kind={self.kind!r}; choose one of {SKILL_KINDS}")
        autocast_dtype(self.autocast)  # raises on an unknown name


@dataclass(frozen=True, kw_only=True)
class TeacherSource:
    """A teacher skill: from a checkpoint, or untrained (smoke runs)."""

    checkpoint: str | None = None
    """A ``train_skill_teacher`` checkpoint: a path, a run folder or "teacher" (of record)."""
    allow_untrained: bool = False
    """Smoke runs only: with no checkpoint, a random teacher of ``options``."""
    options: TeacherConfig = field(default_factory=TeacherConfig)
    """The untrained teacher's network."""


@dataclass(frozen=True, kw_only=True)
class StudentSource:
    """A student skill: from a checkpoint, or untrained (smoke runs)."""

    checkpoint: str | None = None
    """A ``distill_skill`` checkpoint: a path, a run folder or "student" (of record)."""
    allow_untrained: bool = False
    """Smoke runs only: with no checkpoint, a random student of ``options``."""
    options: StudentConfig = field(default_factory=StudentConfig)
    """The untrained student's network."""


def autocast_dtype(name: str | None) -> torch.dtype | None:
    """The dtype of a ``skill.autocast`` setting: "bf16", "fp16" or None (full precision)."""
    if name is None:
        return None
    if name not in AUTOCAST_DTYPES:
        raise ValueError(f"skill.autocast={name!r}; choose one of {sorted(AUTOCAST_DTYPES)} or null")
    return AUTOCAST_DTYPES[name]


def _options(options: Mapping | Any | None) -> dict:
    if dataclasses.is_dataclass(options):
        return dataclasses.asdict(options)
    return dict(plain(options) or {})


def skill_spec(kind: str, options: Mapping | Any | None) -> dict:
    """What a checkpoint stores to rebuild its ``"skill"`` module: kind and network options (a
    mapping or the network's config)."""
    if kind not in SKILL_KINDS:
        raise ValueError(f"skill kind={kind!r}; choose one of {SKILL_KINDS}")
    return {"kind": kind, "options": _options(options)}


def skill_config_of(spec: Mapping) -> TeacherConfig | StudentConfig:
    """The network config of the skill of ``spec`` (``{"kind", "options"}``)."""
    if spec["kind"] not in SKILL_KINDS:
        raise ValueError(f"skill kind={spec['kind']!r}; choose one of {SKILL_KINDS}")
    return dataclass_from(SKILL_CONFIGS[spec["kind"]], _options(spec["options"]))


def build_skill(spec: Mapping) -> TensorDictModuleBase:
    """A fresh skill network of ``spec`` (``{"kind", "options"}``)."""
    cfg = skill_config_of(spec)
    return make_teacher_skill(cfg) if spec["kind"] == "teacher" else StudentSkill(cfg)


def history_steps_of(spec: Mapping) -> int:
    """Joint-history length the skill of ``spec`` reads (teacher 3, student 30 by default)."""
    return skill_config_of(spec).history_steps


def load_skill(checkpoint: str | None, *, device: torch.device, allow_untrained: bool, kind: str,
               options: Mapping | Any | None, option: str = "skill.checkpoint") -> tuple[TensorDictModuleBase, dict]:  # fmt: skip
    """A skill network and its spec, from any checkpoint that stores one (module ``"skill"``).

    Teacher (``train_skill_teacher``), student (``distill_skill``) and planner checkpoints all
    carry ``extra["skill_spec"]``.

    Args:
        checkpoint: path of the checkpoint (or run folder, or record name), or None.
        device: where the network goes.
        allow_untrained: with no checkpoint, build a random ``kind`` skill from ``options``
            (smoke runs only) with a warning; otherwise a missing checkpoint raises.
        option: the config key of ``checkpoint``, for the messages.
    """
    if checkpoint is None:
        if not allow_untrained:
            raise ValueError(f"{option} is required (a {kind} skill checkpoint); set it, or "
                             f"{option.rsplit('.', 1)[0]}.allow_untrained=true for a smoke run with a random skill")
        warnings.warn(f"{option}=null: using an UNTRAINED random {kind} skill (smoke run only)", stacklevel=2)
        spec = skill_spec(kind, options)
        return build_skill(spec).to(device), spec
    state = load_checkpoint(checkpoint, map_location=device, extra=["skill_spec"], modules=["skill"],
                            producer="train_skill_teacher, distill_skill or train_planner")  # fmt: skip
    spec = state["extra"]["skill_spec"]
    skill = build_skill(spec).to(device)
    skill.load_state_dict(state["modules"]["skill"])
    return skill, spec
