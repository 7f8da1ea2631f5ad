"""The packages import downward only: the EOPF never imports the studies, the studies
never the output layer or the command line (read from the source, lazy imports included)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mgflow

ROOT = Path(mgflow.__file__).parent

# package -> the packages it must not import (at module level or inside a function)
FORBIDDEN = {
    "opf": ("mgflow.studies", "mgflow.report", "mgflow.cli"),
    "studies": ("mgflow.report", "mgflow.cli"),
    "case": ("mgflow.opf", "mgflow.studies", "mgflow.report", "mgflow.cli"),
}


def _imports(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_a_package_imports_nothing_above_it(package):
    wrong = [
        f"{path.relative_to(ROOT)}:{line} imports {module}"
        for path in sorted((ROOT / package).glob("*.py"))
        for line, module in _imports(path)
        if any(module == above or module.startswith(above + ".") for above in FORBIDDEN[package])
    ]
    assert not wrong


def test_the_check_sees_an_upward_import(tmp_path: Path):
    """The test above can fail: an import of the studies from inside a function is found."""
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from mgflow.studies.profile import read_profile\n", encoding="utf-8")
    assert (2, "mgflow.studies.profile") in _imports(module)
