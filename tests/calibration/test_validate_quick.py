"""`rbcflow validate calibration --quick --case stretch-kS` end to end: the synthetic stretching
curve (R = n = 5, kS = 6.4e-6 N/m, five forces 5-70 pN, 0.5 um noise of seed 1) calibrated at
R = n = 4, and its rerun in the same --out running nothing.

Marked slow: 70 s on two workers of the 2-core test machine, beside other runs (30 runs: 5
synthetic, 3 x 5 design, 5 refinement, 5 check; 0.011 core-hours for the calibration). The
diameters are compared as changes from rest (docs/calibration.md): it found kS = 6.664e-6 N/m,
95 % interval [5.039e-6, 8.814e-6], the truth inside (0.28 sd off; absolute diameters gave
6.852e-6, 0.47 sd).
The runs are deterministic for one thread count, so the numbers below are those measured; the
tolerance allows the last digits of another machine's floating point.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rbcflow


def _validate(out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.fspath(Path(rbcflow.__file__).resolve().parents[1]))
    env["OMP_NUM_THREADS"] = "1"
    return subprocess.run(
        [sys.executable, "-m", "rbcflow", "validate", "calibration", "--quick", "--case",
         "stretch-kS", "--out", os.fspath(out), "--workers", "2", "--json"],
        capture_output=True, text=True, env=env, timeout=1800,
    )  # fmt: skip


@pytest.mark.slow
def test_the_quick_stretching_case_recovers_its_kS_and_resumes(tmp_path: Path) -> None:
    first = _validate(tmp_path / "v")
    assert first.returncode == 0, first.stderr[-2000:]
    (rec,) = json.loads(first.stdout)
    assert rec["case"] == "stretch-kS" and rec["true"] == 6.4e-6 and rec["grid"] == "5 -> 4"
    assert rec["inside"] and rec["lo95"] < rec["estimate"] < rec["hi95"]
    assert rec["estimate"] == pytest.approx(6.664e-6, rel=0.01)
    # +-0.5 um on ten diameters: kS to ~15 % (1 sd), measured 15 %
    assert 0.04 < rec["sd_log10"] < 0.09
    assert rec["runs"] == 5 * rec["simulations"] and rec["core_h"] > 0
    again = _validate(tmp_path / "v")
    assert again.returncode == 0 and "0 new this session" in again.stderr
    assert json.loads(again.stdout)[0]["estimate"] == rec["estimate"]
