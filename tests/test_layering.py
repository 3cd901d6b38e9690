"""The layering of docs/architecture.md, checked on the source of every module.

groundstation reaches vehicles only through MAVLink, so it imports nothing of sitl or autopilot;
the firmware (autopilot) imports nothing of the simulator (sitl) or the ground station. Imports by
name count too (``importlib.import_module("sitl")``, ``__import__("autopilot.x")``): a string is
as much a dependency as an import statement.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.support import REPO

FORBIDDEN = {
    "groundstation": ("sitl", "autopilot"),
    "autopilot": ("sitl", "groundstation"),
    "sitl": ("groundstation",),
}
_BY_NAME = {"import_module", "__import__", "find_spec"}


def imported_modules(source: str, module: str) -> set[str]:
    """Absolute names of every module ``source`` (the text of ``module``) imports, by statement or by name."""
    tree = ast.parse(source)
    package = module.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                found.add(".".join([*base, node.module] if node.module else base))
            elif node.module:
                found.add(node.module)
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in _BY_NAME and node.args and isinstance(node.args[0], ast.Constant):
                if isinstance(node.args[0].value, str):
                    found.add(node.args[0].value)
    return found


def violations(package: str, root: Path = REPO) -> list[str]:
    bad = []
    for path in sorted((root / package).rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        module = ".".join(rel.parts)
        for name in imported_modules(path.read_text(encoding="utf-8"), module):
            top = name.split(".")[0]
            if top in FORBIDDEN[package]:
                bad.append(f"{path.relative_to(root)} imports {name}")
    return bad


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_respect_the_layering(package):
    assert (REPO / package / "__init__.py").is_file()
    assert violations(package) == []


@pytest.mark.parametrize(
    "source",
    [
        "import sitl",
        "from sitl.vehicles import make_vehicle",
        "import importlib\nmod = importlib.import_module('sitl.runner')",
        "__import__('sitl')",
        "from importlib import import_module\nimport_module('sitl')",
    ],
)
def test_the_check_sees_every_kind_of_import(tmp_path, source):
    pkg = tmp_path / "autopilot"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "bad.py").write_text(source + "\n")
    assert violations("autopilot", tmp_path) == ["autopilot/bad.py imports " + next(
        n for n in imported_modules(source, "autopilot.bad") if n.startswith("sitl"))]


def test_relative_imports_are_resolved():
    assert imported_modules("from ..vehicles import link", "groundstation.run.agent") == {
        "groundstation.vehicles"
    }
    assert imported_modules("from . import x", "groundstation.run.agent") == {"groundstation.run"}
