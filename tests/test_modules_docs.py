"""Every module's docstring example runs, in ``dexhier.modules`` and ``dexhier.objectives`` (they
are the documented usage), and in the env modules named below."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import dexhier.modules
import dexhier.objectives

MODULES = [f"{pkg.__name__}.{m.name}" for pkg in (dexhier.modules, dexhier.objectives)
           for m in pkgutil.iter_modules(pkg.__path__)] + ["dexhier.envs.auto_reset"]  # fmt: skip


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
