"""The tutorials of the documentation site (docs/tutorials/*.py, jupytext percent notebooks)
run from top to bottom without an error, each on coarse settings in about a minute on two cores.

Each notebook is read with jupytext and executed with nbclient in a kernel of this interpreter, in
a temporary directory; a failing cell fails the test with the cell's traceback.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

jupytext = pytest.importorskip(
    "jupytext", reason="the tutorials need jupytext: pip install '.[docs]'"
)
nbclient = pytest.importorskip(
    "nbclient", reason="the tutorials need nbclient: pip install '.[docs]'"
)
pytest.importorskip("ipykernel", reason="the tutorials need ipykernel: pip install '.[docs]'")

import rbcflow  # noqa: E402 - after the skips: they say what is missing first

PACKAGE_ROOT = Path(rbcflow.__file__).resolve().parents[1]
TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"
NAMES = ["first_run", "sweep_and_report", "own_cell_and_load", "calibrate_a_cell"]


def test_every_tutorial_is_tested() -> None:
    assert sorted(p.stem for p in TUTORIALS.glob("*.py")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_tutorial_runs(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    nb = jupytext.read(TUTORIALS / f"{name}.py")
    # The kernel is started from this environment; PYTHONPATH makes it import the rbcflow under
    # test (a source tree with its built extension, or the installed package). Its figures are
    # inline PNGs, no display needed.
    root = str(PACKAGE_ROOT)
    path = os.environ.get("PYTHONPATH", "")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (root, path) if p))
    client = nbclient.NotebookClient(
        nb,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    start = time.perf_counter()
    client.execute()
    wall = time.perf_counter() - start
    print(f"{name}: {wall:.1f} s", file=sys.stderr)
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.get("outputs", [])
        if out.get("output_type") == "error"
    ]
    assert not errors
    # every plt.show() left a figure in the outputs
    shows = sum(c.source.count("plt.show()") for c in nb.cells if c.cell_type == "code")
    images = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.get("outputs", [])
        if "image/png" in out.get("data", {})
    ]
    assert shows > 0 and len(images) >= shows
    # every code cell ran, in order
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1))
