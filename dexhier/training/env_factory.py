"""Build the in-hand envs from their configs, or from plain option mappings.

Example:
    >>> cfg = make_env_config("rotation", {"num_worlds": 4, "scene": {"objects": ["tennis_ball"]}},
    ...                       device="cpu", seed=0)
    >>> cfg.num_worlds, cfg.scene.objects
    (4, ('tennis_ball',))
    >>> make_env_config("rotation", {"depth_noise": {"dropout_prob": 0.05}}, device="cpu", seed=0).depth_noise.dropout_prob
    0.05
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping

from dexhier.config import dataclass_from
from dexhier.envs import ENV_REGISTRY
from dexhier.envs.config import InHandConfig


def make_env_config(task: str, options: Mapping | None, *, device: str, seed: int) -> InHandConfig:
    """The env config of ``task`` ("rotation" or "reorient") from ``options``.

    ``options`` takes every field of the task's config; the dataclass-typed ones (``scene``,
    ``randomization``, ``depth_renderer`` with its ``camera``, ``depth_noise``) as nested
    mappings over their defaults; ``depth: true`` renders the ``depth`` observation.
    """
    if task not in ENV_REGISTRY:
        raise ValueError(f"env task={task!r}; choose one of {sorted(ENV_REGISTRY)}")
    _, cfg_cls = ENV_REGISTRY[task]
    return dataclass_from(cfg_cls, options, device=device, seed=seed)


def make_env(config: InHandConfig, *, device: str, seed: int):
    """The env of ``config`` (a ``RotationConfig`` or a ``ReorientConfig``) on ``device``, seeded
    with ``seed`` (the stage's own: they replace the config's)."""
    for env_cls, cfg_cls in ENV_REGISTRY.values():
        if type(config) is cfg_cls:
            return env_cls(dataclasses.replace(config, device=device, seed=seed))
    raise TypeError(f"no in-hand env takes a {type(config).__name__}; give one of "
                    f"{[c.__name__ for _, c in ENV_REGISTRY.values()]}")


def blank_depth_shape(env, *, consumer: str) -> tuple[int, int] | None:
    """``None`` when ``env`` renders depth; else (with a warning) the ``(height, width)`` of
    its camera, for the blank (all-zero) frames ``consumer`` then sees in its place."""
    if env.config.depth:
        return None
    warnings.warn(f"{consumer} reads 'depth' but env.depth=false: it sees blank (all-zero) depth frames. "
                  "Set env.depth=true for real training.", stacklevel=2)
    cam = env.config.depth_renderer.camera
    return cam.height, cam.width
