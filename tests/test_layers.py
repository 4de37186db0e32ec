"""The package's layers (docs/architecture.md): no import from a higher layer, no import circle.

The contracts are import-linter's (pyproject.toml, [tool.importlinter]): the layers contract over
rbcflow's subpackages and an acyclic-siblings contract inside each. They are checked here on the
package under test, and shown to fail on a copy with an upward import planted, and on one with
a circle planted. One thing import-linter cannot see is the C++ extension: ``from rbcflow
import _core`` reads to it as an import of the package itself (the API), so the contracts ignore
imports of the package root and this module checks that nothing but ``_core`` and submodules is
taken from it.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import rbcflow

PACKAGE = Path(rbcflow.__file__).resolve().parent
CONFIG = Path(__file__).resolve().parents[1] / "pyproject.toml"
LINT = shutil.which("lint-imports") or os.path.join(os.path.dirname(sys.executable), "lint-imports")


def _lint(package: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.fspath(package.parent))
    return subprocess.run(
        [LINT, "--config", os.fspath(CONFIG), "--no-cache"],
        capture_output=True,
        text=True,
        env=env,
        cwd=package.parent,
        timeout=600,
    )


def _copy(tmp_path: Path) -> Path:
    dest = tmp_path / "src" / "rbcflow"
    shutil.copytree(PACKAGE, dest, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    return dest


def test_the_package_keeps_its_layers_and_has_no_circle() -> None:
    res = _lint(PACKAGE)
    print(res.stdout[-1500:])
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Contracts: 4 kept, 0 broken." in res.stdout


def test_a_planted_upward_import_is_caught(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    units = pkg / "solver" / "units.py"
    units.write_text(units.read_text() + "\nfrom rbcflow.study.table import read_table  # noqa\n")
    res = _lint(pkg)
    assert res.returncode != 0
    assert "rbcflow.solver is not allowed to import rbcflow.study" in res.stdout


def test_a_planted_circle_is_caught(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    data = pkg / "study" / "data.py"  # the report imports the data model; now the reverse too
    data.write_text(data.read_text() + "\nimport rbcflow.study.report  # noqa\n")
    res = _lint(pkg)
    assert res.returncode != 0
    assert "No import circle between the modules of a subpackage BROKEN" in res.stdout


def _root_imports(path: Path) -> list[tuple[int, str]]:
    """(line, name) of every ``from rbcflow import name`` and ``import rbcflow`` in a module."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), os.fspath(path))):
        if isinstance(node, ast.ImportFrom) and node.module == "rbcflow" and node.level == 0:
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, "rbcflow") for a in node.names if a.name == "rbcflow"]
    return found


def test_nothing_but_the_extension_and_submodules_is_taken_from_the_package_root() -> None:
    submodules = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()} - {"__init__"}
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "__init__.py":
            continue
        for line, name in _root_imports(path):
            if name == "rbcflow" or (name != "_core" and name not in submodules):
                bad.append(f"{path.relative_to(PACKAGE)}:{line}: {name}")
    assert not bad, bad


def _exempt(node: ast.AST) -> bool:
    """A module or function whose docstring says why it is long ("longer than ...")."""
    return "longer than" in (ast.get_docstring(node) or "").lower()  # type: ignore[arg-type]


def test_modules_and_functions_stay_small() -> None:
    """No module over ~400 lines and no function over ~80 (docstring not counted), but those
    whose docstring says why."""
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        n = len(path.read_text().splitlines())
        if n > 400 and not _exempt(tree):
            long.append(f"{path.relative_to(PACKAGE)}: {n} lines")
        for node in ast.walk(tree):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            body = node.body
            has_doc = ast.get_docstring(node) is not None
            start = body[1].lineno if has_doc and len(body) > 1 else body[0].lineno
            lines = (node.end_lineno or start) - start + 1
            if lines > 80 and not _exempt(node):
                long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}: {lines}")
    print("\n".join(long))
    assert not long, long
