"""The calibration's observation readers (rbcflow.calibration.simulate.observe) on a real run's
outputs, and the recovery suite's own reading of the same run (rbcflow.calibration.recovery).

One tiny stretching run (R = n = 5, 35 pN, mu_m = 0, a = 6: 4 ms of loading, 1.2 ms of
relaxation, sampled every 6 us; ~10 000 steps, 4-8 s on one core) is made once for the module.
Its summary.json and timeseries.csv are what every calibration reads, so the readers are held
to the run's own numbers: a value at a sample's time is that sample, between two samples it is
their linear interpolation, relaxation times count from the release, t_R is the run's fit, and
the steady diameters are the summary's calipers.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rbcflow
from rbcflow.calibration.data import Dataset, Observation
from rbcflow.calibration.recovery import CASES, phase_samples, write_experiment
from rbcflow.calibration.rest import model_rest
from rbcflow.calibration.simulate import loaded_steady, observe

STRETCH = Path(__file__).resolve().parents[2] / "examples" / "stretch.toml"
SETTINGS = {
    "numerics.radius_lattice": "5", "numerics.mesh_frequency": "5",
    "numerics.time_acceleration": "6", "cell.mu_m": "0", "load.strength": '"35 pN"',
    "protocol.max_load_time": '"4 ms"', "protocol.max_relax_time": '"1.2 ms"',
    "protocol.sample_interval": '"6 us"', "output.snapshot_interval": "0",
    "output.checkpoint_interval": "0",
}  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("readers") / "run"
    sets = [a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]
    env = dict(os.environ, PYTHONPATH=os.fspath(Path(rbcflow.__file__).resolve().parents[1]))
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, "-m", "rbcflow", "--threads", "1", "run", os.fspath(STRETCH),
           "--out", os.fspath(out), "--no-progress", *sets]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


def _summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text())


def _dyn(quantity: str, phase: str, times: list[float]) -> Dataset:
    obs = tuple(Observation(quantity, 0, 0.0, 0.01, i, t, phase) for i, t in enumerate(times))
    return Dataset("dynamics", (35e-12,), obs)


def test_dynamics_values_are_the_samples_and_their_interpolation(run: Path) -> None:
    ts = pd.read_csv(run / "timeseries.csv")
    s = _summary(run)
    load = ts[ts["phase"] == "loading"]
    rel = ts[ts["phase"] == "relaxation"]
    release = s["loading"]["duration_s"]
    # the release is the first relaxation sample and the loading's last (same step, same time)
    assert rel["time_s"].iloc[0] == pytest.approx(release, rel=1e-12)
    assert load["time_s"].iloc[-1] == pytest.approx(release, rel=1e-12)
    t = load["time_s"].to_numpy()
    k = len(t) // 3
    mid = 0.5 * (t[k] + t[k + 1])
    got = observe(_dyn("D", "loading", [t[k], mid, 10.0]), [run])
    d = load["D"].to_numpy()
    assert got[0] == d[k]  # at a sample's time: the sample itself, exactly
    assert got[1] == pytest.approx(0.5 * (d[k] + d[k + 1]), rel=1e-12)  # halfway: the mean
    assert got[2] == d[-1]  # past the phase's end: its last value
    # relaxation rows count from the release: t = 0 is D(0) = D_av of the summary
    tr = rel["time_s"].to_numpy() - release
    got = observe(_dyn("D", "relaxation", [0.0, tr[40]]), [run])
    assert got[0] == pytest.approx(s["D_av"], rel=1e-9) and got[1] == rel["D"].iloc[40]
    # the diameters are the calipers' columns
    got = observe(_dyn("axial_um", "relaxation", [tr[40]]), [run])
    assert got[0] == rel["caliper_axial_um"].iloc[40]
    # the relaxation decays: 1.2 ms is a third of this membrane's t_R (~3.5 ms), D falls by
    # exp(-1/3) = 0.72 to within the fit's stretched exponent; measured 0.69
    assert 0.6 < observe(_dyn("D", "relaxation", [tr[-1]]), [run])[0] / s["D_av"] < 0.85


def test_times_and_steady_diameters_are_the_summary_s(run: Path) -> None:
    s = _summary(run)
    times = Dataset(
        "times", (35e-12,), (Observation("t_R", 0, 0.0, 1.0, 0), Observation("t_L", 0, 0, 1, 1))
    )
    assert observe(times, [run]) == [s["t_R"], s["t_L"]]
    static = Dataset(
        "static_stretch",
        (35e-12,),
        (Observation("axial_um", 0, 0.0, 0.5, 0), Observation("transverse_um", 0, 0.0, 0.5, 0)),
    )
    # 4 ms of loading at mu_m = 0 is not steady (its fitted t_L is ~1.8 ms, the steady
    # criterion did not hold): the diameters are NaN, left out of the surrogate
    assert not loaded_steady(s) and s["loading"]["duration_s"] < 5 * s["t_L"]
    assert all(math.isnan(v) for v in observe(static, [run]))
    # the same run with its loading marked steady gives the summary's calipers
    summary = run / "summary.json"
    steady = {**s, "loading": {**s["loading"], "converged": True}}
    summary.write_text(json.dumps(steady))
    try:
        assert loaded_steady(steady)
        got = observe(static, [run])
    finally:
        summary.write_text(json.dumps(s))
    assert got == [s["caliper_um"]["axial"], s["caliper_um"]["transverse"]]
    # five fitted t_L of loading count as steady without the criterion
    assert loaded_steady({"t_L": 1e-3, "loading": {"converged": False, "duration_s": 5e-3}})
    # a missing run gives NaN, never an exception
    assert all(math.isnan(v) for v in observe(times, [run.parent / "absent"]))


def test_the_recovery_suite_reads_the_same_values_as_the_calibration(run: Path) -> None:
    ts = pd.read_csv(run / "timeseries.csv")
    samples = phase_samples(ts, 15)
    assert [p for p, _, _ in samples].count("relaxation") == 15
    rel0 = [t for p, t, _ in samples if p == "relaxation"][0]
    assert rel0 == 0.0  # from the release
    assert min(t for p, t, _ in samples if p == "loading") > 0  # D(0) = 0 left out
    # the suite times relaxation rows from the first relaxation sample, the calibration from the
    # summary's loading duration: the two agree to rounding, so noise-free data are the model
    for q, col in (("D", "D"), ("axial_um", "caliper_axial_um")):
        for phase in ("loading", "relaxation"):
            picked = [(t, row[col]) for p, t, row in samples if p == phase]
            got = observe(_dyn(q, phase, [t for t, _ in picked]), [run])
            assert np.allclose(got, [v for _, v in picked], rtol=1e-9, atol=0)


def test_a_synthetic_experiment_file_reads_back(run: Path, tmp_path: Path) -> None:
    from rbcflow.calibration.experiment import load_experiment

    for name in ("curve-mu_m", "curve-kS-mu_m", "tR-mu_m"):
        case = CASES[name]
        path = write_experiment(case, tmp_path / name, True, 3, [run])
        exp = load_experiment(path)
        assert exp.space.keys == tuple(case.truth) and exp.data.kind == case.kind
        assert exp.resolved["numerics"]["radius_lattice"] == 4.0  # the coarser grid of --quick
        for key, (lo, hi) in case.bounds.items():  # the runs start from the bounds' middle
            (p,) = [p for p in exp.space.params if p.key == key]
            assert p.start == pytest.approx(math.sqrt(lo * hi), rel=1e-12)
        if name == "tR-mu_m":  # t_R times (1 + 0.1 z): within 5 sd of the run's fit
            (o,) = exp.data.observations
            t_r = _summary(run)["t_R"]
            assert abs(o.value / t_r - 1) < 0.5 and o.sd == pytest.approx(0.1 * o.value)
        else:  # 15 rows per phase, D with its propagated sd or the diameters at 0.5 um
            n = len(exp.data.observations)
            assert n == (30 if case.quantity == "D" else 60)
            if case.quantity != "D":  # as changes from the synthetic run's own exact rest
                assert np.all(exp.data.sd == 0.5)
                rest = model_rest(run)
                assert exp.data.rest_um is not None
                (a, a_sd), (b, b_sd) = exp.data.rest_um
                assert (a, b) == (rest["axial_um"], rest["transverse_um"])
                assert math.isnan(a_sd) and math.isnan(b_sd)  # exact: the rows keep 0.5 um


def test_diameters_as_changes_are_each_run_s_change_from_its_first_sample(run: Path) -> None:
    ts = pd.read_csv(run / "timeseries.csv")
    first = ts.iloc[0]
    # the rest shape: the first sample, at t = 0 of the loading, before the load acts; at
    # R = n = 5 the mesh's rest caliper along the load is 7.717 um (docs/calibration.md)
    assert first["phase"] == "loading" and first["time_s"] == 0.0
    rest = model_rest(run)
    assert rest == {"axial_um": first["caliper_axial_um"],
                    "transverse_um": first["caliper_transverse_um"]}  # fmt: skip
    assert rest["axial_um"] == pytest.approx(7.717, abs=5e-4)
    load = ts[ts["phase"] == "loading"]
    times = [float(load["time_s"].iloc[i]) for i in (40, 200)]
    obs = tuple(
        Observation(q, 0, 0.0, 0.5, i, t, "loading")
        for i, t in enumerate(times)
        for q in ("axial_um", "transverse_um")
    )
    absolute = observe(Dataset("dynamics", (35e-12,), obs), [run])
    changed = Dataset("dynamics", (35e-12,), obs, rest_um=((7.7, 0.0), (7.7, 0.0)))
    got = observe(changed, [run])
    # each value less the run's own rest diameter along its axis (not the data's rest); the
    # axial one grows and the transverse one shrinks under the 35 pN load
    want = [v - rest[o.quantity] for v, o in zip(absolute, obs, strict=True)]
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    assert got[2] > got[0] > 0 > got[1]
    # a missing run's rest is NaN, and so is every change read from it
    assert all(math.isnan(v) for v in model_rest(run.parent / "absent").values())
    assert all(math.isnan(v) for v in observe(changed, [run.parent / "absent"]))
