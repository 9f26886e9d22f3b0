"""Build the in-hand envs from plain option mappings (the ``env:`` section of a stage config).

Example:
    >>> cfg = make_env_config("rotation", {"num_worlds": 4, "scene": {"objects": ["tennis_ball"]}},
    ...                       device="cpu", seed=0)
    >>> cfg.num_worlds, cfg.scene.objects
    (4, ('tennis_ball',))
    >>> make_env_config("rotation", {"depth_noise": {"dropout_prob": 0.05}}, device="cpu", seed=0).depth_noise.dropout_prob
    0.05
"""

from __future__ import annotations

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


def make_env(task: str, options: Mapping | None, *, device: str, seed: int):
    """The env of ``task`` built from ``options`` (see :func:`make_env_config`)."""
    env_cls, _ = ENV_REGISTRY[task]
    return env_cls(make_env_config(task, options, device=device, seed=seed))


def blank_depth_shape(env, *, consumer: str) -> tuple[int, int] | None:
    """``None`` when ``env`` renders depth; else (with a warning) the ``(height, width)`` of
    its camera, for the blank (all-zero) frames ``consumer`` then sees in its place."""
    if env.config.depth:
        return None
    warnings.warn(f"{consumer} reads 'depth' but env.depth=false: it sees blank (all-zero) depth frames. "
                  "Set env.depth=true for real training.", stacklevel=2)
    cam = env.config.depth_renderer.camera
    return cam.height, cam.width
