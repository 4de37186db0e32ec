"""A real calibration end to end: the example stretching curve (made by the solver at kS = 5.3e-6
N/m on the same coarse settings) read back by `rbcflow calibrate`, then resumed.

Marked slow: on the 2-core test machine, both cores shared with another study, it took 118 s on
two workers (a design of 3 x 4 runs of 8-27 s each, one refinement and the check: 20 runs,
0.035 core-hours) and found kS = 5.306e-6 N/m, 95 % interval [4.42e-6, 6.37e-6]; the rerun took
3 s and ran nothing. That is above the suite's budget for one test. Run it with
``pytest -m slow tests/calibration``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rbcflow

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "calibration" / "stretch-curve.toml"


def _calibrate(out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.fspath(Path(rbcflow.__file__).resolve().parents[1]))
    return subprocess.run(
        [sys.executable, "-m", "rbcflow", "calibrate", os.fspath(EXAMPLE), "--out",
         os.fspath(out), "--workers", "2"],
        capture_output=True, text=True, env=env, timeout=1800,
    )  # fmt: skip


@pytest.mark.slow
def test_the_example_curve_gives_back_its_kS_and_a_rerun_runs_nothing(tmp_path: Path) -> None:
    out = tmp_path / "calib"
    first = _calibrate(out)
    assert first.returncode == 0, first.stderr[-2000:]
    result = json.loads((out / "calibration.json").read_text())
    kS = result["estimate"]["cell.kS"]
    lo, hi = result["intervals"]["lo95"]["cell.kS"], result["intervals"]["hi95"]["cell.kS"]
    # the data are the solver's own at 5.3e-6 N/m and this resolution: found inside the interval
    # and within 2 % (the surrogate's error between the direct runs)
    assert lo <= 5.3e-6 <= hi and kS == pytest.approx(5.3e-6, rel=0.02)
    assert result["runs_count"] == 4 * result["simulations"] and result["core_h"] > 0
    assert all(r["status"] == "done" for r in result["runs"])
    again = _calibrate(out)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "0 new this session" in again.stdout
    assert json.loads((out / "calibration.json").read_text())["estimate"] == result["estimate"]
