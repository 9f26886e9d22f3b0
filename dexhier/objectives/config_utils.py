"""Build validated dataclass configs from plain mappings (hydra/omegaconf nodes, YAML dicts).

Lists become tuples (the dataclasses are hashable and frozen where the envs need it), a
mapping given for a dataclass-typed field becomes that dataclass (so ``env.depth_noise.*`` or
``env.depth_renderer.camera.*`` work from the command line), and unknown keys raise with the
list of valid ones, so a typo in a config never passes silently.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def plain(value: Any) -> Any:
    """Recursively turn omegaconf containers into dicts/lists (identity for plain values)."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # omegaconf absent: values are plain already
        return value
    if isinstance(value, DictConfig | ListConfig):
        return OmegaConf.to_container(value, resolve=True)
    return value


def _tupled(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def dataclass_from(cls: type[T], options: Mapping | None, **overrides: Any) -> T:
    """``cls(**options, **overrides)`` with lists as tuples and nested mappings as dataclasses;
    raises on keys ``cls`` (or a nested dataclass) lacks.

    Args:
        cls: a dataclass type.
        options: its fields as a mapping; a mapping value for a dataclass field updates the
            field's default (or builds its type where it has none), recursively.
        overrides: values that win over ``options``, used as they are.

    Example:
        >>> from dexhier.envs.config import InHandConfig
        >>> cfg = dataclass_from(InHandConfig, {"depth_noise": {"gaussian_std": 0.005}})
        >>> type(cfg.depth_noise).__name__, cfg.depth_noise.gaussian_std
        ('DepthNoiseConfig', 0.005)
    """
    options = dict(plain(options) or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"{cls.__name__} has no option(s) {unknown}; valid options: {sorted(names)}")
    values = {k: _nested(cls, k, v) if isinstance(v, Mapping) else _tupled(v) for k, v in options.items()}
    values.update(overrides)
    return cls(**values)


def _nested(cls: type, name: str, value: Mapping) -> Any:
    """``value`` applied to the dataclass field ``cls.name``: over the field's default where it
    has one (so ``{"camera": {"height": 48}}`` keeps the rest of that default camera), else
    built into the field's dataclass type; kept as a dict where the field is no dataclass."""
    field = next(f for f in dataclasses.fields(cls) if f.name == name)
    base = field.default if field.default is not dataclasses.MISSING else None
    if field.default_factory is not dataclasses.MISSING:
        base = field.default_factory()
    try:
        if dataclasses.is_dataclass(base) and not isinstance(base, type):
            return _updated(base, value)
        field_type = _field_type(cls, name)
        if isinstance(field_type, type) and dataclasses.is_dataclass(field_type):
            return dataclass_from(field_type, value)
    except ValueError as exc:
        raise ValueError(f"{cls.__name__}.{name}: {exc}") from exc
    return {k: _tupled(v) for k, v in value.items()}


def _updated(base: Any, options: Mapping) -> Any:
    """A copy of the dataclass instance ``base`` with ``options`` (nested mappings likewise)."""
    names = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"{type(base).__name__} has no option(s) {unknown}; valid options: {sorted(names)}")
    values = {}
    for k, v in options.items():
        current = getattr(base, k)
        nested = isinstance(v, Mapping) and dataclasses.is_dataclass(current) and not isinstance(current, type)
        values[k] = _updated(current, v) if nested else _tupled(v)
    return dataclasses.replace(base, **values)


def _field_type(cls: type, name: str) -> Any:
    try:
        return typing.get_type_hints(cls)[name]
    except NameError as exc:  # an annotation that cannot be resolved at run time
        raise TypeError(f"cannot resolve the type of {cls.__name__}.{name} to build it from a mapping: {exc}") from exc
