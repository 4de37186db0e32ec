"""The experiment file of `rbcflow calibrate`: a good file parses into what it says; every bad
input of docs/calibration.md gives exit status 2 and one line naming the setting, through the
command line's own main (nothing runs: the checks come before any simulation)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rbcflow.calibration.experiment import load_experiment
from rbcflow.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GOOD_CSV = "force_pN,axial_um,transverse_um\n10,8.49,7.29\n25,9.30,6.76\n40,9.96,6.35\n"
GOOD = {
    "base": f'base = "{EXAMPLES / "stretch.toml"}"',
    "set": '[set]\n"numerics.radius_lattice" = 5\n"numerics.mesh_frequency" = 5',
    "data": '[data]\nkind = "static_stretch"\nfile = "curve.csv"\nsd = "0.3 um"',
    "estimate": '[estimate]\n"cell.kS" = ["2e-6 N/m", "2e-5 N/m"]',
    "fixed": '[fixed]\n"cell.mu_m" = 0',
}


def _write(tmp: Path, csv: str = GOOD_CSV, **parts: str) -> Path:
    (tmp / "curve.csv").write_text(csv)
    text = "\n".join({**GOOD, **parts}.values()) + "\n"
    path = tmp / "exp.toml"
    path.write_text(text)
    return path


def test_the_example_parses_into_its_runs_data_and_bounds() -> None:
    exp = load_experiment(EXAMPLES / "calibration" / "stretch-curve.toml")
    assert exp.setup == "stretch" and exp.data.kind == "static_stretch"
    assert exp.data.loads == pytest.approx((10e-12, 25e-12, 40e-12, 60e-12), rel=1e-12)
    assert len(exp.data.observations) == 8  # axial and transverse at each of four forces
    assert exp.data.sd == pytest.approx([0.3e0] * 8)  # "0.3 um" in the file's unit, um
    (kS,) = exp.space.params
    assert (kS.key, kS.lo, kS.hi, kS.start) == ("cell.kS", 2e-6, 2e-5, 5.3e-6)
    assert exp.resolved["cell"]["mu_m"] == 0.0 and exp.resolved["numerics"]["radius_lattice"] == 5
    # the unit cube of log10: the start 5.3e-6 sits log10(2.65) / 1 decade up the range
    assert exp.space.start_unit()[0] == pytest.approx(math.log10(2.65), rel=1e-12)


def test_dynamics_and_times_files_parse(tmp_path: Path) -> None:
    csv = "time_s,phase,D\n0.001,loading,0.05\n0.002,loading,0.08\n0,relaxation,0.1\n"
    csv += "0.002,relaxation,0.04\n"
    data = '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.005'
    est = '[estimate]\n"cell.kS" = ["2e-6 N/m", "2e-5 N/m"]\n'
    est += '"cell.mu_m" = ["1e-8 N s/m", "1e-6 N s/m"]'
    exp = load_experiment(_write(tmp_path, csv, data=data, estimate=est, fixed=""))
    assert (
        exp.data.loads == (35e-12,) and [o.phase for o in exp.data.observations][2] == "relaxation"
    )
    assert exp.space.keys == ("cell.kS", "cell.mu_m")
    # the base's mu_m (1.59e-7 N s/m) is the start; a times file with a start given:
    times = '[data]\nkind = "times"\nload = "35 pN"\n[data.values]\nt_R = ["4 ms", "0.4 ms"]\n'
    times += 't_L = ["3 ms", "0.3 ms"]\nD_av = [0.1, 0.01]'
    one = '[estimate]\n"cell.mu_m" = {min = "1e-8 N s/m", max = "1e-6 N s/m", start = "1e-7 N s/m"}'
    exp = load_experiment(_write(tmp_path, data=times, estimate=one, fixed=""))
    assert [o.value for o in exp.data.observations] == pytest.approx([4e-3, 3e-3, 0.1])
    assert exp.space.params[0].start == 1e-7


def test_noisy_values_past_what_the_load_gives_are_accepted_within_three_sd(
    tmp_path: Path,
) -> None:
    # at a small force the axial diameter exceeds the transverse one by ~0.5 um, less than the
    # 0.5 um noise of each: a measured pair can come out reversed (1.2 um < 3 * 0.71 um here)
    csv = "force_pN,axial_um,transverse_um\n5,7.6,8.8\n20,9.0,6.9\n"
    data = '[data]\nkind = "static_stretch"\nfile = "curve.csv"\nsd = "0.5 um"'
    exp = load_experiment(_write(tmp_path, csv, data=data))
    assert [o.value for o in exp.data.observations][:2] == [7.6, 8.8]
    # D of noisy diameters near rest can be negative: -0.02 with sd 0.01 is 2 sd below 0
    csv = "time_s,phase,D,D_sd\n0.001,loading,-0.02,0.01\n0.002,loading,0.06,0.01\n"
    data = '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"'
    est = '[estimate]\n"cell.mu_m" = ["1e-8 N s/m", "1e-6 N s/m"]'
    exp = load_experiment(_write(tmp_path, csv, data=data, estimate=est, fixed=""))
    assert exp.data.values.tolist() == [-0.02, 0.06] and exp.data.sd.tolist() == [0.01, 0.01]


CH = GOOD["data"] + '\ndiameters = "change"'  # changes from rest
DYN = (
    '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.01\ndiameters = "change"'
)
BAD = [
    # (what, parts, csv, the setting the one line must name)
    ("missing column", {}, "force_pN,axial_um\n10,8.5\n", "missing column(s) transverse_um"),
    ("force data for a flow", {"base": f'base = "{EXAMPLES / "shear.toml"}"'}, GOOD_CSV,
     "force data need setup = 'stretch'"),
    ("a rate for stretching",
     {"data": '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "10 1/s"'},
     "time_s,phase,D\n0.001,loading,0.05\n0.002,loading,0.06\n", "data.load = '10 1/s'"),
    ("reversed bounds", {"estimate": '[estimate]\n"cell.kS" = ["2e-5 N/m", "2e-6 N/m"]'},
     GOOD_CSV, "estimate.cell.kS.max = '2e-6 N/m': must be above min"),
    ("bounds excluding the base value",
     {"estimate": '[estimate]\n"cell.kS" = ["1e-5 N/m", "2e-5 N/m"]'}, GOOD_CSV,
     "lies outside the bounds"),
    ("bounds in the wrong unit", {"estimate": '[estimate]\n"cell.kS" = ["2e-6 Pa s", "1 N/m"]'},
     GOOD_CSV, "wrong dimension"),
    ("a log bound at zero", {"estimate": '[estimate]\n"cell.mu_m" = [0, "1e-6 N s/m"]',
                             "fixed": ""}, GOOD_CSV, "estimate.cell.mu_m.min = 0: must be > 0"),
    ("not estimable", {"estimate": '[estimate]\n"cell.radius" = ["3 um", "4 um"]'}, GOOD_CSV,
     "not an estimable parameter"),
    ("estimated and fixed", {"fixed": '[fixed]\n"cell.kS" = "5e-6 N/m"'}, GOOD_CSV,
     "also held in [fixed]"),
    ("negative diameter", {}, "force_pN,axial_um,transverse_um\n10,8.5,-7.2\n20,9,7\n",
     "row 1: transverse_um = -7.2: a diameter must be in (0, 100] um"),
    # sd 0.3 um on each: 3 sd of the difference is 1.27 um, 1.5 um below is outside the noise
    ("axial below transverse", {}, "force_pN,axial_um,transverse_um\n10,8.5,7.2\n20,5.5,7.0\n",
     "row 2: axial_um = 5.5: below transverse_um = 7 by more than 3 sd"),
    ("force out of range", {}, "force_pN,axial_um,transverse_um\n10,8.5,7.2\n500,12,5\n",
     "row 2: force_pN = 500.0: must be in (0, 200] pN"),
    ("D outside [0, 1)",
     {"data": '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.01'},
     "time_s,phase,D\n0.001,loading,0.05\n0.002,loading,1.2\n", "row 2: D = 1.2"),
    ("D below 0 beyond its noise",
     {"data": '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.01'},
     "time_s,phase,D\n0.001,loading,-0.031\n0.002,loading,0.06\n",
     "row 1: D = -0.031: a Taylor deformation is in [0, 1) (below 0 only within 3 sd)"),
    ("non-increasing times",
     {"data": '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.01'},
     "time_s,phase,D\n0.002,loading,0.05\n0.002,loading,0.06\n", "row 2: time_s = 0.002"),
    ("an unknown phase",
     {"data": '[data]\nkind = "dynamics"\nfile = "curve.csv"\nload = "35 pN"\nsd = 0.01'},
     "time_s,phase,D\n0.001,load,0.05\n", "phase = 'load': one of loading, relaxation"),
    ("a bad sd", {"data": '[data]\nkind = "static_stretch"\nfile = "curve.csv"\nsd = "0.3 s"'},
     GOOD_CSV, "data.sd = '0.3 s'"),
    ("too few values without sd",
     {"data": '[data]\nkind = "static_stretch"\nfile = "curve.csv"',
      "estimate": '[estimate]\n"cell.kS" = ["2e-6 N/m", "2e-5 N/m"]\n'
                  '"cell.kalpha" = ["1e-4 N/m", "1e-3 N/m"]'},
     "force_pN,axial_um,transverse_um\n10,8.5,7.2\n", "need more values than parameters"),
    ("a missing data file", {"data": '[data]\nkind = "static_stretch"\nfile = "none.csv"'},
     GOOD_CSV, "data.file = 'none.csv': no such file"),
    ("a design point the solver refuses", {"set": '[set]\n"numerics.radius_lattice" = 5'},
     GOOD_CSV, "gives particle Reynolds number"),
    ("an unknown key", {"fixed": '[fixed]\n"cell.moduls" = 1'}, GOOD_CSV,
     "fixed.cell.moduls = 1: unknown configuration key"),
    ("an unknown diameters mode", {"data": GOOD["data"] + '\ndiameters = "relative"'}, GOOD_CSV,
     "data.diameters = 'relative': one of change, absolute"),
    ("rest diameters with absolute ones",
     {"data": GOOD["data"] + "\nrest_axial_um = 7.8\nrest_transverse_um = 7.7"}, GOOD_CSV,
     'data.rest_axial_um = 7.8: only with diameters = "change"'),
    ("one rest diameter", {"data": CH + "\nrest_axial_um = 7.8"}, GOOD_CSV,
     "required with data.rest_axial_um"),
    ("changes without a rest", {"data": CH}, GOOD_CSV, "no rest diameters: give a row at"),
    ("a rest row and a rest in [data]",
     {"data": CH + "\nrest_axial_um = 7.8\nrest_transverse_um = 7.7"},
     "force_pN,axial_um,transverse_um\n0,7.8,7.7\n10,8.5,7.2\n20,9,7\n",
     "row 1: axial_um = '7.8': a second rest row: the rest diameters are also given in [data]"),
    ("a negative rest diameter",
     {"data": CH + "\nrest_axial_um = -7.8\nrest_transverse_um = 7.7"}, GOOD_CSV,
     "data.rest_axial_um = -7.8: a diameter must be in (0, 100] um"),
    ("a rest sd of 0",
     {"data": CH + "\nrest_axial_um = [7.8, 0]\nrest_transverse_um = 7.7"}, GOOD_CSV,
     "its sd must be > 0 um"),
    ("changes of D", {"data": DYN}, "time_s,phase,D\n0.001,loading,0.05\n",
     "data.diameters = 'change': D is a ratio of diameters"),
    ("changes of times",
     {"data": '[data]\nkind = "times"\nload = "35 pN"\nvalues.t_R = ["4 ms", "0.4 ms"]\n'
               'diameters = "change"'}, GOOD_CSV, "times have no diameters"),
    ("a force-0 row of absolute diameters", {},
     "force_pN,axial_um,transverse_um\n0,7.8,7.7\n10,8.5,7.2\n20,9,7\n",
     'row 1: force_pN = 0.0: must be in (0, 200] pN (the range of load.strength for stretch; 0, '
     'the rest diameters, only with diameters = "change")'),
    ("a grid check at the runs' own resolution", {"method": "[method]\ngrid_check = 5"},
     GOOD_CSV, "method.grid_check = 5: is the runs' own resolution: name a second one"),
    ("a grid check the runs refuse", {"method": "[method]\ngrid_check = 3"}, GOOD_CSV,
     "method.grid_check = 3: the runs at R = n = 3 are refused"),
    ("a negative grid check", {"method": "[method]\ngrid_check = -1"}, GOOD_CSV,
     "method.grid_check = -1: must be an integer >= 0"),
]  # fmt: skip


@pytest.mark.parametrize(("what", "parts", "csv", "expected"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, what: str, parts: dict, csv: str, expected: str
) -> None:
    path = _write(tmp_path, csv, **parts)
    rc = main(["calibrate", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2, (what, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rbcflow: error: "), err
    assert expected in lines[0], lines[0]
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_the_dry_run_prints_the_design_and_its_cost(capsys: pytest.CaptureFixture) -> None:
    rc = main(["calibrate", str(EXAMPLES / "calibration" / "stretch-curve.toml"), "--dry-run"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0
    # 3 values of kS (the bounds and their geometric middle, 6.32e-6) x 4 forces, then the total
    assert len(out) == 13 and sum("kS 6.325e-06" in line for line in out) == 4
    assert "load 60 pN" in out[3] and "core-h" in out[0]
    assert "design of 3 parameter set(s) x 4 load(s) = 12 runs" in out[-1]
    assert "up to 7 more set(s)" in out[-1]  # max_iterations 6 and the check


def test_changes_from_rest_subtract_the_rest_row_or_the_given_rest(tmp_path: Path) -> None:
    change = GOOD["data"] + '\ndiameters = "change"'
    # a row at force 0 is the rest: not a run, subtracted from every row, its sd (the data's
    # 0.3 um) added in quadrature to each row's: sqrt(0.3^2 + 0.3^2) = 0.4243 um
    rest_row = "force_pN,axial_um,transverse_um\n0,7.80,7.75\n" + GOOD_CSV.split("\n", 1)[1]
    exp = load_experiment(_write(tmp_path, rest_row, data=change))
    assert exp.data.loads == pytest.approx((10e-12, 25e-12, 40e-12), rel=1e-12)
    assert exp.data.change and exp.data.rest_um == ((7.80, 0.3), (7.75, 0.3))
    # 8.49 - 7.80, 7.29 - 7.75, ... to rounding of the decimal inputs
    want = [0.69, -0.46, 1.50, -0.99, 2.16, -1.40]
    assert np.allclose(exp.data.values, want, rtol=0, atol=1e-12)
    assert np.allclose(exp.data.sd, math.hypot(0.3, 0.3), rtol=1e-12)
    # the rest given in [data], with an sd of 0.4 um: 0.3 and 0.4 combine to exactly 0.5 um;
    # a bare number is exact (the rows keep their 0.3 um)
    given = change + "\nrest_axial_um = [7.9, 0.4]\nrest_transverse_um = 7.7"
    exp = load_experiment(_write(tmp_path, GOOD_CSV, data=given))
    assert np.allclose(exp.data.values, [0.59, -0.41, 1.40, -0.94, 2.06, -1.35], atol=1e-12)
    assert np.allclose(exp.data.sd, [0.5, 0.3] * 3, rtol=1e-12)
    assert exp.to_dict()["data"]["diameters"] == "change"
