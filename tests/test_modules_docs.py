"""Every module's docstring example runs (they are the documented usage)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import dexhier.modules

MODULES = [m.name for m in pkgutil.iter_modules(dexhier.modules.__path__)]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"dexhier.modules.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
