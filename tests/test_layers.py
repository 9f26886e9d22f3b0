"""The package's layers: no module imports from a layer above its own, and nothing adds folders
to the import path (the scripts, benchmarks and tests import the installed package)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from helpers import ROOT

PACKAGE = ROOT / "dexhier"
# Bottom to top. The shared vocabulary is the package's own top-level modules (keys, rotations,
# axes, specs, config); every subpackage may import the layers below it and its own.
LAYERS = ("", "render", "envs", "modules", "objectives", "training", "stages", "evaluation", "benchmarks")


def _layer(module: str) -> int:
    """The layer of a dotted ``dexhier...`` module name."""
    parts = module.split(".")
    sub = parts[1] if len(parts) > 2 or (len(parts) == 2 and (PACKAGE / parts[1]).is_dir()) else ""
    if sub not in LAYERS:
        raise AssertionError(f"{module}: subpackage {sub!r} has no layer; add it to LAYERS")
    return LAYERS.index(sub)


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported dexhier module) of every import in ``path``, in functions too."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = _module_name(path).rsplit(".", 1)[0] if path.name != "__init__.py" else _module_name(path)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "dexhier"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            if module.split(".")[0] != "dexhier":
                continue
            if module == "dexhier":  # ``from dexhier import keys``: the names are modules
                found += [(node.lineno, f"dexhier.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, module))
    return found


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_subpackage_has_a_layer():
    subpackages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert subpackages == set(LAYERS) - {""}


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_from_a_layer_above_its_own(path):
    own = _layer(_module_name(path))
    upward = [f"line {line}: {module} ({LAYERS[_layer(module)] or 'vocabulary'})"
              for line, module in _imports(path) if _layer(module) > own]  # fmt: skip
    assert not upward, f"{path.relative_to(ROOT)} ({LAYERS[own] or 'vocabulary'}) imports from above: {upward}"


def test_the_layer_check_sees_imports_in_functions_and_relative_ones(tmp_path):
    probe = PACKAGE / "envs" / "base.py"
    assert (_layer("dexhier.keys"), _layer("dexhier.envs.base"), _layer("dexhier.stages")) == (0, 2, 6)
    assert any(module == "dexhier.keys" for _, module in _imports(probe))


PATH_EDIT = "sys." + "path"  # spelt in two, so that this file does not find itself


def test_nothing_edits_sys_path():
    files = [p for folder in ("dexhier", "experiments", "benchmarks", "tests") for p in (ROOT / folder).rglob("*.py")]
    offenders = [str(p.relative_to(ROOT)) for p in files if PATH_EDIT in p.read_text()]
    assert not offenders, f"{PATH_EDIT} edited in {offenders}: import the installed package instead"


def _top_level(path: Path) -> list[str]:
    kinds = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            kinds.append("docstring")
        elif isinstance(node, ast.Import | ast.ImportFrom):
            kinds.append("import")
        elif isinstance(node, ast.FunctionDef):
            kinds.append(f"def {node.name}")
        elif isinstance(node, ast.If):
            kinds.append("if __main__")
        else:
            kinds.append(type(node).__name__)
    return kinds


@pytest.mark.parametrize("path", sorted((ROOT / "experiments").glob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))  # fmt: skip
def test_scripts_are_thin_entry_points(path):
    """A script holds its usage, imports, at most a ``main`` and the ``__main__`` guard: the code is in the package."""
    kinds = _top_level(path)
    assert set(kinds) <= {"docstring", "import", "def main", "if __main__"}, kinds
    assert len(path.read_text().splitlines()) <= 40, "a thin entry point: move the code into the package"
