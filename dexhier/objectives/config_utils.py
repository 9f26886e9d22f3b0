"""Build validated dataclass configs from plain mappings (hydra/omegaconf nodes, YAML dicts).

Lists become tuples (the dataclasses are hashable and frozen where the envs need it) and
unknown keys raise with the list of valid ones, so a typo in a config never passes silently.
"""

from __future__ import annotations

import dataclasses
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
    """``cls(**options, **overrides)`` with lists as tuples; raises on keys ``cls`` lacks.

    Args:
        cls: a dataclass type.
        options: its fields as a mapping (nested dataclass fields must be built by the caller
            and passed in ``overrides``).
        overrides: values that win over ``options``.
    """
    options = dict(plain(options) or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"{cls.__name__} has no option(s) {unknown}; valid options: {sorted(names)}")
    values = {k: _tupled(v) for k, v in options.items()}
    values.update(overrides)
    return cls(**values)
