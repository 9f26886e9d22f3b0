"""Every module's docstring example runs (they are the documented usage): the modules,
objectives, training, stages and evaluation packages, and the shared modules named below."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import dexhier.evaluation
import dexhier.modules
import dexhier.objectives
import dexhier.stages
import dexhier.training

PACKAGES = (dexhier.modules, dexhier.objectives, dexhier.training, dexhier.stages, dexhier.evaluation)
MODULES = [f"{pkg.__name__}.{m.name}" for pkg in PACKAGES for m in pkgutil.iter_modules(pkg.__path__)] + [
    "dexhier.stages", "dexhier.envs.auto_reset", "dexhier.envs.decomposition", "dexhier.keys", "dexhier.rotations", "dexhier.axes", "dexhier.config"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
