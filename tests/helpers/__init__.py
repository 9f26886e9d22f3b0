"""Helpers shared by the tests: the repository's paths and the OpenGL probe of the video tests.

``helpers.scenes`` holds the renderer's toy scenes, ``helpers.obs`` synthetic module inputs,
``helpers.ppo`` a PPO learner on synthetic data and its host-read check, ``helpers.stages``
the stages' composed configs and a minibatch of each PPO stage.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"
GL_SKIP = "no OpenGL backend for MuJoCo's renderer: install libegl1 and libgl1-mesa-dri, or libosmesa6"


def has_gl() -> bool:
    """Whether MuJoCo's OpenGL renderer has a backend here (the rendered-video tests need one)."""
    from dexhier.envs.video import select_gl_backend

    try:
        select_gl_backend()
    except RuntimeError:
        return False
    return True
