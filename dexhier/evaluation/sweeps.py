"""Robustness sweeps: every contender's success at each level of one perturbation.

One loop (:func:`run_sweep`) serves the three sweeps; each sweep only says how its levels
change the env options (:class:`SweepLevel`):

* ``noise``: the observation noise of the object pose (σ_r rad, σ_p m);
* ``physics``: the domain-randomization ranges widened about their centres by a factor
  (0 = the nominal physics, 1 = training ranges, 2 = twice as wide), low ends floored;
* ``objects``: named object sets, e.g. the training objects against the held-out ones
  (``dexhier.envs.objects.HELDOUT_OBJECTS``).

Each sweep writes ``sweep_<name>.csv`` / ``.md`` and, with matplotlib, ``sweep_<name>.png``.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tqdm.auto import tqdm

from dexhier.config import updated
from dexhier.envs import RandomizationConfig, ReorientConfig
from dexhier.evaluation.contenders import Contender, select
from dexhier.evaluation.episodes import with_goal
from dexhier.evaluation.plots import plot_sweep
from dexhier.evaluation.tables import write_table

RANGE_FIELDS = ("mass", "friction", "kp", "kd")  # (low, high) ranges: widened about the centre
SCALAR_FIELDS = ("com_offset", "push_scale")  # magnitudes from zero: multiplied


@dataclass(frozen=True)
class SweepLevel:
    """One level of a sweep.

    Args:
        label: the level's name (CSV ``level`` column, x tick of categorical sweeps).
        value: the numeric x of the plot, or None for a categorical sweep.
        overrides: env options replaced at this level (``dexhier.config.updated``: nested
            ``scene``/``randomization`` options merge key by key).
        columns: extra CSV columns that describe the level.
    """

    label: str
    value: float | None
    overrides: dict
    columns: dict = field(default_factory=dict)


@dataclass(frozen=True)
class NoiseSweepConfig:
    """Observation-noise sweep. levels: ``(sigma_r rad, sigma_p m)`` pairs."""

    enabled: bool = True
    levels: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.05, 0.005), (0.1, 0.01), (0.15, 0.015))


@dataclass(frozen=True)
class PhysicsSweepConfig:
    """Physics-randomization sweep.

    Args:
        enabled: run it.
        levels: width factors of the randomization ranges about their centres.
        fields: which ``RandomizationConfig`` fields scale (ranges: mass, friction, kp, kd;
            magnitudes: com_offset, push_scale); the others keep the env's values.
        floors: lowest allowed low end per range field (a widened range is clipped there,
            with a warning; the CSV shows the effective range).
    """

    enabled: bool = True
    levels: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0)
    fields: tuple[str, ...] = RANGE_FIELDS + SCALAR_FIELDS
    floors: Mapping[str, float] = field(default_factory=lambda: {"mass": 0.005, "friction": 0.05, "kp": 0.5,
                                                                 "kd": 0.005})  # fmt: skip

    def __post_init__(self) -> None:
        unknown = sorted(set(self.fields) - set(RANGE_FIELDS + SCALAR_FIELDS))
        if unknown:
            raise ValueError(f"sweeps.physics.fields: unknown {unknown}; choose from {RANGE_FIELDS + SCALAR_FIELDS}")
        no_floor = sorted(f for f in self.fields if f in RANGE_FIELDS and f not in self.floors)
        if no_floor:
            raise ValueError(f"sweeps.physics.floors must name a floor for {no_floor}")
        if any(level < 0 for level in self.levels):
            raise ValueError(f"sweeps.physics.levels must be >= 0, got {self.levels}")


@dataclass(frozen=True)
class ObjectSweepConfig:
    """Object-set sweep. groups: level name → object names (``SceneConfig.objects``)."""

    enabled: bool = True
    groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepsConfig:
    """What the sweeps run.

    Args:
        contenders: ``<policy>/<state>`` names (see ``dexhier.evaluation.contenders``) drawn in every sweep.
        protocol: the goal protocol of the sweeps (so3 | single | multi).
        progress: tqdm bar over (level, contender) pairs.
        noise, physics, objects: the three sweeps.
    """

    contenders: tuple[str, ...] = ("hierarchy/noisy", "heuristic/noisy", "baseline/noisy")
    protocol: str = "so3"
    progress: bool = True
    noise: NoiseSweepConfig = field(default_factory=NoiseSweepConfig)
    physics: PhysicsSweepConfig = field(default_factory=PhysicsSweepConfig)
    objects: ObjectSweepConfig = field(default_factory=ObjectSweepConfig)


def noise_levels(cfg: NoiseSweepConfig) -> list[SweepLevel]:
    return [SweepLevel(f"σr={r:g} σp={p:g}", float(r), {"object_rot_noise": float(r), "object_pos_noise": float(p)},
                       {"sigma_r": float(r), "sigma_p": float(p)}) for r, p in cfg.levels]  # fmt: skip


def scaled_randomization(base: RandomizationConfig, cfg: PhysicsSweepConfig, level: float) -> dict:
    """The randomization options of ``base`` with ``cfg.fields`` widened by ``level``."""
    rand = dataclasses.asdict(base)
    if not rand["enabled"]:
        raise ValueError("the physics sweep needs env.randomization.enabled=true")
    for name in cfg.fields:
        if name in SCALAR_FIELDS:
            rand[name] = float(rand[name]) * level
            continue
        lo, hi = rand[name]
        centre, half = (lo + hi) / 2, (hi - lo) / 2
        new_lo = centre - level * half
        if new_lo < cfg.floors[name]:
            warnings.warn(f"physics sweep level {level:g}: {name} low end {new_lo:.4g} clipped to the floor "
                          f"{cfg.floors[name]:g}", stacklevel=2)  # fmt: skip
            new_lo = cfg.floors[name]
        rand[name] = [new_lo, max(new_lo, centre + level * half)]
    return rand


def physics_levels(cfg: PhysicsSweepConfig, base: RandomizationConfig) -> list[SweepLevel]:
    levels = []
    for level in cfg.levels:
        rand = scaled_randomization(base, cfg, float(level))
        cols = {"range_scale": float(level)}
        cols.update({n: (f"{rand[n][0]:.4g}..{rand[n][1]:.4g}" if n in RANGE_FIELDS else rand[n]) for n in cfg.fields})
        levels.append(SweepLevel(f"×{level:g}", float(level), {"randomization": rand}, cols))
    return levels


def object_levels(cfg: ObjectSweepConfig) -> list[SweepLevel]:
    if not cfg.groups:
        raise ValueError("sweeps.objects.groups is empty: name at least one object set (or enabled=false)")
    return [SweepLevel(name, None, {"scene": {"objects": list(objs)}}, {"objects": "+".join(objs)})
            for name, objs in cfg.groups.items()]  # fmt: skip


def run_sweep(name: str, levels: Sequence[SweepLevel], contenders: Sequence[Contender], env: ReorientConfig, *,
              protocol: str, episodes: int, out_dir: Path, plt, xlabel: str, title: str,
              progress: bool = True) -> list[dict]:  # fmt: skip
    """Evaluate every contender at every level; write ``sweep_<name>`` CSV/MD (+ PNG with ``plt``)."""
    if not levels or not contenders:
        raise ValueError(f"sweep {name!r} has no levels or no contenders")
    rows = []
    pairs = list(itertools.product(levels, contenders))
    for level, contender in tqdm(pairs, desc=f"sweep {name}", disable=not progress):
        opts = with_goal(updated(env, level.overrides), protocol, episodes)
        row = contender.evaluate(opts)
        head = {"policy": row.pop("policy"), "state": row.pop("state"), "protocol": protocol, "level": level.label,
                "x": level.value}  # fmt: skip
        rows.append({**head, **level.columns, **row})
    write_table(rows, out_dir, name=f"sweep_{name}")
    if plt is not None:
        plot_sweep(plt, rows, out=out_dir / f"sweep_{name}.png", xlabel=xlabel, title=title)
    return rows


def run_sweeps(cfg: SweepsConfig, contenders: Mapping[str, Contender], env: ReorientConfig, *, episodes: int,
               out_dir: Path, plt) -> dict[str, list[dict]]:  # fmt: skip
    """The enabled sweeps of ``cfg`` over its contenders; rows by sweep name."""
    chosen = select(contenders, cfg.contenders, purpose="sweeps")
    sweeps = []
    if cfg.noise.enabled:
        sweeps.append(("noise", noise_levels(cfg.noise), "σ_r (rad), with the σ_p of each level",
                       "observation noise"))  # fmt: skip
    if cfg.physics.enabled:
        sweeps.append(("physics", physics_levels(cfg.physics, env.randomization),
                       "randomization range width (× training)", "physics randomization"))  # fmt: skip
    if cfg.objects.enabled:
        sweeps.append(("objects", object_levels(cfg.objects), "object set", "held-out objects"))
    return {name: run_sweep(name, levels, chosen, env, protocol=cfg.protocol, episodes=episodes,
                            out_dir=out_dir, plt=plt, xlabel=xlabel, title=title, progress=cfg.progress)
            for name, levels, xlabel, title in sweeps}  # fmt: skip


