"""The public API (rbcflow/__init__.py) is the API and nothing else: its names stay functions
whatever submodules are imported (no submodule shares a name with them, and the package's class
is the plain module type)."""

import importlib
import inspect
import types

import pytest

import rbcflow


def test_the_api_names_survive_every_submodule_import() -> None:
    for name in (
        "rbcflow.study.report",
        "rbcflow.study.spec",
        "rbcflow.study.coordinator",
        "rbcflow.driver.runner",
        "rbcflow.cli.run",
        "rbcflow.cli.sweep",
        "rbcflow.cli.report",
        "rbcflow.cli.calibrate",
        "rbcflow.calibration.api",
    ):
        importlib.import_module(name)
    assert type(rbcflow) is types.ModuleType
    assert sorted(rbcflow.__all__) == sorted(
        ["RunResult", "__version__", "calibrate", "load_config", "plan", "report", "run", "sweep"]
    )
    for name in ("run", "sweep", "report", "load_config", "plan", "calibrate"):
        assert inspect.isfunction(getattr(rbcflow, name)), name
    assert list(inspect.signature(rbcflow.sweep).parameters) == [
        "sweep_file", "out", "workers", "threads_per_run", "scheduler", "max_retries", "quiet"
    ]  # fmt: skip
    assert list(inspect.signature(rbcflow.run).parameters) == [
        "config", "out", "threads", "progress", "set", "overrides"
    ]  # fmt: skip


def test_plan_is_the_dry_run_as_a_table() -> None:
    """rbcflow.plan gives, per point, what ``rbcflow sweep --dry-run`` prints, and its totals."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    sweep = Path(__file__).resolve().parents[1] / "examples" / "paper-quick.toml"
    table = rbcflow.plan(sweep, workers=2, measure_speed=True)
    assert 0.05 < table.attrs["speed_factor"] < 20  # a reading, not a bound: any machine
    assert len(table) == 81 and table["point"].is_unique
    assert set(table["time_acceleration"]) == {"auto"}
    assert (table["est_steps"] <= table["max_steps"]).all()
    assert table.attrs["est_core_h"] == pytest.approx(table["est_core_h"].sum(), rel=1e-12)
    assert table.attrs["wall_h_64"] <= table.attrs["wall_h"] <= table.attrs["est_core_h"]
    assert table.attrs["wall_h_64"] >= table["est_core_h"].max()
    env = dict(os.environ, PYTHONPATH=os.fspath(Path(rbcflow.__file__).resolve().parents[1]))
    dry = subprocess.run(
        [sys.executable, "-m", "rbcflow", "sweep", os.fspath(sweep), "--dry-run", "--workers", "2"],
        capture_output=True, text=True, env=env, timeout=240, check=True,
    ).stdout  # fmt: skip
    assert f"estimated {table.attrs['est_core_h']:.3g} core-hours at the reference speed" in dry
    # the dry run scales the wall time by the speed it measured here, plan() does not
    assert "x the reference" in dry and "estimated wall time here:" in dry
