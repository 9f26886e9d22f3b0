"""Build validated dataclass configs from plain mappings (hydra/omegaconf nodes, YAML dicts).

Lists become tuples (the dataclasses are hashable and frozen where the envs need it), a
mapping given for a dataclass-typed field becomes that dataclass (so ``env.depth_noise.*`` or
``env.depth_renderer.camera.*`` work from the command line), and unknown keys raise with the
list of valid ones, so a typo in a config never passes silently.
"""

from __future__ import annotations

import dataclasses
import types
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
    if isinstance(value, list | tuple):
        return tuple(_tupled(v) for v in value)
    if isinstance(value, Mapping):
        return {k: _tupled(v) for k, v in value.items()}
    return value


def dataclass_from(cls: type[T], options: Mapping | None, **overrides: Any) -> T:
    """``cls(**options, **overrides)`` with lists as tuples and nested mappings as dataclasses;
    raises on keys ``cls`` (or a nested dataclass) lacks.

    Args:
        cls: a dataclass type.
        options: its fields as a mapping. A mapping given for a dataclass field (``X`` or
            ``X | None``) updates the field's default, or builds ``X`` where the default is no
            ``X`` instance, recursively; ``None`` for a field that does not allow None means
            the field's default (as ``scene: null`` in a YAML file).
        overrides: values that win over ``options``, used as they are.

    Example:
        >>> from dexhier.envs.config import InHandConfig
        >>> cfg = dataclass_from(InHandConfig, {"depth_noise": {"gaussian_std": 0.005}})
        >>> type(cfg.depth_noise).__name__, cfg.depth_noise.gaussian_std
        ('DepthNoiseConfig', 0.005)
    """
    values = _field_values(cls, options, base=None)
    values.update(overrides)
    return cls(**values)


def updated(instance: T, options: Mapping | None) -> T:
    """``instance`` (a dataclass) with the fields of ``options`` replaced, as :func:`dataclass_from`
    reads them: a mapping for a dataclass field updates that field's value key by key.

    Example:
        >>> from dexhier.envs import ReorientConfig
        >>> cfg = updated(ReorientConfig(), {"goal": "multi", "scene": {"objects": ["lemon"]}})
        >>> cfg.goal, cfg.scene.objects, cfg.scene.hull_vertices == ReorientConfig().scene.hull_vertices
        ('multi', ('lemon',), True)
    """
    return dataclasses.replace(instance, **_field_values(type(instance), options, base=instance))


def _field_values(cls: type, options: Mapping | None, base: Any) -> dict[str, Any]:
    """The validated field values of dataclass ``cls`` given in ``options``; ``base`` (an
    instance of ``cls`` or None) supplies the defaults of nested dataclass fields."""
    options = dict(plain(options) or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"{cls.__name__} has no option(s) {unknown}; valid options: {sorted(names)}")
    return {name: _field_value(cls, name, value, base) for name, value in options.items()}


def _field_value(cls: type, name: str, value: Any, base: Any) -> Any:
    value = plain(value)
    annotation = _annotation(cls, name)
    target = _dataclass_in(annotation)
    if target is None:
        if isinstance(value, Mapping) and not _allows_mapping(annotation):
            raise TypeError(f"{cls.__name__}.{name} is a {annotation}, not a nested section; got {dict(value)}")
        return _tupled(value)
    default = getattr(base, name) if base is not None else _default(cls, name)
    if value is None:
        return None if type(None) in typing.get_args(annotation) else default
    if not isinstance(value, Mapping):
        return value  # an instance already (a wrong type fails in the dataclass itself)
    try:
        if isinstance(default, target):
            return dataclasses.replace(default, **_field_values(target, value, default))
        return dataclass_from(target, value)
    except ValueError as exc:
        raise ValueError(f"{cls.__name__}.{name}: {exc}") from exc


def _annotation(cls: type, name: str) -> Any:
    try:
        return typing.get_type_hints(cls)[name]
    except NameError as exc:  # an annotation that cannot be resolved at run time
        raise TypeError(f"cannot resolve the type of {cls.__name__}.{name}: {exc}") from exc


def _dataclass_in(annotation: Any) -> type | None:
    """The dataclass type of a field annotated ``X`` or ``X | None``, else None."""
    candidates = [a for a in typing.get_args(annotation) if a is not type(None)] or [annotation]
    if len(candidates) == 1 and isinstance(candidates[0], type) and dataclasses.is_dataclass(candidates[0]):
        return candidates[0]
    return None


def _allows_mapping(annotation: Any) -> bool:
    union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    members = typing.get_args(annotation) if union else (annotation,)
    return any(a is Any or a in (dict, Mapping) or typing.get_origin(a) in (dict, Mapping) for a in members)


def _default(cls: type, name: str) -> Any:
    field = next(f for f in dataclasses.fields(cls) if f.name == name)
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None if field.default is dataclasses.MISSING else field.default
