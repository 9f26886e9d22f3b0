"""Every module's docstring example runs, in ``dexhier.modules``, ``dexhier.objectives`` and
``dexhier.training`` (they are the documented usage), and in the shared modules named below."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import dexhier.modules
import dexhier.objectives
import dexhier.training

MODULES = [f"{pkg.__name__}.{m.name}" for pkg in (dexhier.modules, dexhier.objectives, dexhier.training)
           for m in pkgutil.iter_modules(pkg.__path__)] + ["dexhier.envs.auto_reset", "dexhier.keys", "dexhier.rotations",
                                                           "dexhier.axes", "dexhier.config"]  # fmt: skip


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
