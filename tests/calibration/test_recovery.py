"""The recovery suite's parts that need no simulation: the noise model (seeded, at the stated
levels), the records, the cases' runs through the run's own checks, and the bootstrap's
interval against the exact one of a linear model."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rbcflow.calibration import recovery as rc
from rbcflow.calibration.data import Dataset, Observation
from rbcflow.calibration.estimate import run_estimate
from rbcflow.calibration.experiment import Method
from rbcflow.calibration.parameters import Parameter, Space
from rbcflow.calibration.store import Store
from rbcflow.calibration.validation import case_records, pick_cases
from rbcflow.errors import ConfigError
from rbcflow.study.spec import load_sweep

N = 20_000  # draws: the sd of a sample sd is sd / sqrt(2 N) = 0.5 %, its mean's sd / 141


def test_the_noise_is_seeded_and_at_the_stated_levels() -> None:
    a = rc.noisy_diameters(np.full(N, 8.0), np.random.default_rng(5))
    assert np.array_equal(a, rc.noisy_diameters(np.full(N, 8.0), np.random.default_rng(5)))
    # diameters +-0.5 um: within 4 of the estimates' own sds (0.0025 um and 0.0035 um)
    assert np.std(a - 8.0) == pytest.approx(0.5, abs=0.01)
    assert abs(np.mean(a - 8.0)) < 0.015
    rng = np.random.default_rng(6)
    pairs = [rc.noisy_time(0.04, rng) for _ in range(N)]
    values = np.array([v for v, _ in pairs])
    # times +-10 %: relative sd 0.1 (to 2 %), unbiased, each value's sd the 10 % of it
    assert np.std(values / 0.04 - 1) == pytest.approx(0.1, rel=0.02)
    assert abs(np.mean(values / 0.04 - 1)) < 0.003
    assert all(s == pytest.approx(0.1 * v, rel=1e-12) for v, s in pairs)


def test_the_sd_of_D_is_what_the_diameters_errors_give_it() -> None:
    rng = np.random.default_rng(7)
    a, b = rc.noisy_diameters(np.full(N, 10.0), rng), rc.noisy_diameters(np.full(N, 6.0), rng)
    d = (a - b) / (a + b)
    # 2 * 0.5 * sqrt(136) / 256 = 0.0456; the Monte Carlo sd agrees to its own 0.5 % (2 % given:
    # the linearisation's error at 5 % relative noise is far below)
    assert float(rc.d_sd(10.0, 6.0)) == pytest.approx(2 * 0.5 * math.sqrt(136) / 256, rel=1e-12)
    assert np.std(d) == pytest.approx(float(rc.d_sd(10.0, 6.0)), rel=0.02)


def test_a_stretching_curve_s_rows_are_the_noisy_calipers_in_pN_and_um() -> None:
    summaries = [{"load": f * 1e-12, "caliper_um": {"axial": 9.0 + f / 50, "transverse": 7.0}}
                 for f in (5, 35, 70)]  # fmt: skip
    header, rows = rc.static_rows(summaries, np.random.default_rng(1))
    again = rc.static_rows(summaries, np.random.default_rng(1))[1]
    assert header[:3] == ["force_pN", "axial_um", "transverse_um"] and rows == again
    assert [r[0] for r in rows] == pytest.approx([5, 35, 70], rel=1e-12)
    assert all(r[3] == r[4] == 0.5 for r in rows)
    err = np.array([[r[1] - 9.0 - r[0] / 50, r[2] - 7.0] for r in rows])
    assert np.all(np.abs(err) < 5 * 0.5) and np.any(err != 0)  # noise, of the stated size


@pytest.mark.parametrize("quick", [True, False])
def test_every_case_s_runs_pass_the_run_s_checks(quick: bool) -> None:
    """The synthetic points and the calibration's at the corners of the bounds (the design's
    extremes) through rbcflow.study.spec.load_sweep: box, Mach and Reynolds numbers, stiffness.
    At R = 4 the paper's 12 um box is too narrow for the 4-point kernel; --quick widens it."""
    fine, coarse = rc.RESOLUTIONS[quick]
    for case in rc.CASES.values():
        sweep = load_sweep(rc.synthetic_sweep(case, fine, quick))
        assert len(sweep.points) == len(case.forces_pN)
        cfg = case.config(coarse, quick)
        corners = itertools.product(*case.bounds.values())
        points = [
            {**dict(zip(case.bounds, c, strict=True)), "load.strength": f * 1e-12, "name": f"p{i}"}
            for i, (c, f) in enumerate(itertools.product(corners, case.forces_pN))
        ]
        assert len(load_sweep({"name": "c", **cfg, "points": points}).points) == len(points)
        assert cfg["numerics"]["radius_lattice"] == coarse and cfg["box"]["size"][1] >= 12e-6


def _result(lo: float | None, hi: float | None, identifiable: bool = True) -> dict:
    key = "cell.kS"
    return {
        "estimate": {key: 6.0e-6},
        "intervals": {
            "lo95": {key: lo}, "hi95": {key: hi}, "sd_log10": {key: 0.02 if lo else None},
            "identifiable": {key: identifiable}, "message": "" if identifiable else "no",
        },
        "simulations": 5, "runs_count": 25, "core_h": 0.04, "converged": True,
    }  # fmt: skip


def test_a_record_says_whether_the_truth_is_inside_its_interval() -> None:
    case = rc.CASES["stretch-kS"]  # truth 6.4e-6 N/m
    (inside,) = case_records(case, _result(5.5e-6, 6.6e-6), {"grid": "6 -> 5"})
    assert inside["inside"] and inside["passed"] and inside["true"] == 6.4e-6
    assert (inside["simulations"], inside["runs"], inside["core_h"]) == (5, 25, 0.04)
    # log10(6.0 / 6.4) / 0.02 = -1.40 sd
    assert inside["error_sd"] == pytest.approx(math.log10(6.0 / 6.4) / 0.02, rel=1e-12)
    (outside,) = case_records(case, _result(5.5e-6, 6.3e-6), {})
    assert not outside["inside"] and not outside["passed"]
    (free,) = case_records(case, _result(None, None, False), {})
    assert not free["passed"] and free["error_sd"] is None and free["message"] == "no"
    assert [c.name for c in pick_cases(["tR-mu_m", "tR-mu_m"])] == ["tR-mu_m"]
    with pytest.raises(ConfigError, match="--case = 'x': one of stretch-kS, tR-mu_m"):
        pick_cases(["x"])


SLOPES = np.linspace(0.5, 2.0, 20)
SD = 0.1


def linear(p: dict[str, float]) -> np.ndarray:
    """y_i = s_i log10(kS / 1e-5): a linear model the RBF (with its linear term) reproduces."""
    return SLOPES * math.log10(p["cell.kS"] / 1e-5)


def test_the_bootstrap_matches_the_exact_interval_of_a_linear_model() -> None:
    space = Space((Parameter("cell.kS", 1e-6, 1e-4, 3e-6),))
    y = np.random.default_rng(11).normal(0.0, SD, len(SLOPES))
    data = Dataset(
        "times", (1e-11,), tuple(Observation("t_R", 0, float(v), SD, i) for i, v in enumerate(y))
    )
    method = Method(bootstrap=400, check_weakest=False, seed=3)
    result = run_estimate(space, data, Store(None, linear, len(SLOPES)), method)
    exact = SD / math.sqrt(np.sum(SLOPES**2))  # the least-squares sd of log10 kS
    x_hat = np.sum(SLOPES * y) / np.sum(SLOPES**2)
    assert math.log10(result.fit.params["cell.kS"] / 1e-5) == pytest.approx(x_hat, abs=1e-6)
    assert result.fit.intervals.sd_log10[0] == pytest.approx(exact, rel=1e-4)
    b = result.bootstrap
    assert b["resamples"] == 400
    # a bootstrap over the rows estimates the sd from the residuals' own scatter: the sandwich
    # sqrt(sum s_i^2 r_i^2) / sum s_i^2, which this draw (residuals' rms 0.078, below the 0.1
    # stated) puts at 0.69 of the exact sd. Measured: bootstrap / sandwich 1.06 (seeds 11-13:
    # 1.06, 1.05, 0.98); 400 resamples scatter it by ~1 / sqrt(800) = 3.5 %: 10 % allowed
    res = y - SLOPES * x_hat
    sandwich = math.sqrt(np.sum(SLOPES**2 * res**2)) / np.sum(SLOPES**2)
    assert b["sd_log10"]["cell.kS"] == pytest.approx(sandwich, rel=0.10)
    assert b["sd_log10"]["cell.kS"] == pytest.approx(exact, rel=0.35)
    assert b["lo95"]["cell.kS"] < result.fit.params["cell.kS"] < b["hi95"]["cell.kS"]
    again = run_estimate(space, data, Store(None, linear, len(SLOPES)), method).bootstrap
    assert again == b  # seeded: the same resamples


def test_the_figure_leaves_the_caller_s_matplotlib_backend_alone(tmp_path) -> None:
    """calibrate in a notebook: its figure must not switch the kernel's backend to Agg (it did,
    and plt.show() after rbcflow.calibrate showed nothing)."""
    import matplotlib
    import matplotlib.pyplot as plt

    from rbcflow.calibration.figure import draw

    before = matplotlib.get_backend()
    plt.switch_backend("pdf")
    try:
        obs = tuple(Observation(q, i, 8.0 + i, 0.5, i) for i in range(2)
                    for q in ("axial_um", "transverse_um"))  # fmt: skip
        data = Dataset("static_stretch", (1e-11, 2e-11), obs)
        draw(tmp_path / "c.png", data, data.values + 0.1, np.array([data.values]), "t")
        assert matplotlib.get_backend() == "pdf" and not plt.get_fignums()
    finally:
        plt.switch_backend(before)
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("args", "expected"),
    [(["--case", "kS"], "--case = 'kS': one of stretch-kS"), (["--workers", "0"], "--workers")],
)
def test_bad_arguments_of_the_suite_exit_2_with_one_line(
    args: list[str], expected: str, capsys: pytest.CaptureFixture
) -> None:
    from rbcflow.cli import main

    rc_ = main(["validate", "calibration", "--quick", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc_ == 2 and len(err) == 1 and err[0].startswith("rbcflow: error: ")
    assert expected in err[0], err
