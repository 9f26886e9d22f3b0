"""Shared pytest set-up: the one CPU/GPU device helper and the `gpu` marker."""

from __future__ import annotations

import pytest
import torch


def _cuda_available() -> bool:
    return torch.cuda.is_available()


def pytest_collection_modifyitems(config, items):
    if _cuda_available():
        return
    skip = pytest.mark.skip(reason="needs CUDA")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def device() -> str:
    """The device tests run on: CUDA when present, else the CPU."""
    return "cuda" if _cuda_available() else "cpu"


def has_gl() -> bool:
    """Whether MuJoCo's OpenGL renderer has a backend here (the rendered-video tests need one)."""
    from dexhier.envs.video import select_gl_backend

    try:
        select_gl_backend()
    except RuntimeError:
        return False
    return True
