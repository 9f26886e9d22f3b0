"""Shared pytest set-up: the CPU/GPU device fixture and the `gpu` marker (skipped without CUDA).

Shared helpers (paths, the OpenGL probe, scenes, synthetic inputs) are in ``tests/helpers``.
"""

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
