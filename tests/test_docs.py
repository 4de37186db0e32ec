"""The documentation site builds with ``mkdocs build --strict``, its generated reference lists
every public name and every configuration key, and the docstring examples of the public modules
run.

The strict build does not execute the tutorials (RBCFLOW_DOCS_EXECUTE=false): each is executed
by its own test in tests/test_tutorials.py.
"""

from __future__ import annotations

import doctest
import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import rbcflow
import rbcflow.config
import rbcflow.config.run_config
import rbcflow.errors

ROOT = Path(__file__).resolve().parents[1]


def _require_docs_tools() -> None:
    for module in ("mkdocs", "material", "mkdocstrings_handlers.python", "mkdocs_jupyter"):
        pytest.importorskip(module, reason=f"{module} is not installed: pip install '.[docs]'")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    _require_docs_tools()
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, RBCFLOW_DOCS_EXECUTE="false", NO_MKDOCS_2_WARNING="1")
    # The hook imports rbcflow.config: the one under test (a source tree or the installed one).
    package_root = str(Path(rbcflow.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(out / "html"),
        ],  # fmt: skip
        env=env,
        cwd=out,  # mkdocs-jupyter's cache goes here, not into the repository
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "html"


def _text(page: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text(encoding="utf-8")))


def test_site_has_every_section_and_tutorial(site: Path) -> None:
    for page in (
        "index.html",
        "getting-started/index.html",
        "configuration/index.html",
        "validation/index.html",
        "performance/index.html",
        "reference/api/index.html",
        "reference/configuration/index.html",
        "reference/errors/index.html",
        "tutorials/first_run/index.html",
        "tutorials/sweep_and_report/index.html",
        "tutorials/own_cell_and_load/index.html",
        "tutorials/calibrate_a_cell/index.html",
        "calibration/index.html",
    ):
        assert (site / page).is_file(), page
    # the tutorial pages carry their code (unexecuted in this build)
    assert "rbcflow.sweep(" in _text(site / "tutorials/sweep_and_report/index.html")
    assert "rbcflow.calibrate(" in _text(site / "tutorials/calibrate_a_cell/index.html")


def test_api_reference_lists_every_public_name(site: Path) -> None:
    text = _text(site / "reference/api/index.html")
    for name in rbcflow.__all__:
        if name == "__version__":
            continue
        assert re.search(rf"\b{name}\b", text), name
        assert getattr(rbcflow, name).__doc__, name
    # the docstrings' sections are rendered, not shown as raw text
    assert "Parameters" in text and "----------" not in text


def test_configuration_reference_is_the_schema(site: Path) -> None:
    text = _text(site / "reference/configuration/index.html")
    assert "rbcflow:config-keys" not in text  # the marker was replaced
    rows = rbcflow.config.describe_schema()
    assert [r[0] for r in rows] == rbcflow.config.all_keys()
    for key, unit, _default, _allowed in rows:
        assert key in text, key
        if unit:
            assert unit in text, (key, unit)
    # every default and range as the schema has it
    for section, keys in rbcflow.config.SCHEMA.items():
        for name, spec in keys.items():
            if spec.kind == "choice":
                assert ", ".join(spec.choices) in text, name
            elif spec.kind in ("quantity", "int") and spec.lo is not None:
                assert spec.range_text() in text, f"{section}.{name}"
            if spec.kind == "quantity" and spec.default is not None:
                assert f"{spec.default:g} {spec.unit}".strip() in text, f"{section}.{name}"
    # the embedded default, verbatim
    first = rbcflow.config.DEFAULT_TOML.splitlines()[0]
    assert first in text


@pytest.mark.parametrize(
    "module", [rbcflow, rbcflow.config.run_config, rbcflow.errors], ids=lambda m: m.__name__
)
def test_docstring_examples_run(module, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # examples that write files (all skipped) would write here
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
    if module is not rbcflow.errors:
        assert result.attempted > 0
