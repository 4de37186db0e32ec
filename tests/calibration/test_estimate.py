"""The estimate on analytic stand-ins for the simulations (known parameters, fixed seeds):
recovery inside the 95 % intervals, a ratio-only model reported as not separately identifiable,
the stopping rule, the intervals' algebra, and resume (no new model calls on a second call)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rbcflow.calibration import intervals as iv
from rbcflow.calibration.api import run_calibration
from rbcflow.calibration.data import Dataset, Observation
from rbcflow.calibration.estimate import run_estimate, should_stop
from rbcflow.calibration.experiment import Method, load_experiment
from rbcflow.calibration.parameters import Parameter, Space
from rbcflow.calibration.store import Store
from rbcflow.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SPACE = Space((Parameter("cell.kS", 2e-6, 2e-5, 5e-6), Parameter("cell.mu_m", 1e-8, 1e-6, 1e-7)))
TRUE = {"cell.kS": 7.1e-6, "cell.mu_m": 2.3e-7}
FORCES = np.array([5, 20, 40, 70]) * 1e-12
TIMES = np.linspace(0.5e-3, 5e-3, 8)


def both(p: dict[str, float]) -> np.ndarray:
    """D_av(F) set by kS alone, t_R(F) (ms) by mu_m / kS and 1 / kS: both identifiable."""
    kS, mu = p["cell.kS"], p["cell.mu_m"]
    d = FORCES / (FORCES + 30e-12 * kS / 5.3e-6)
    t_r = (mu / kS) * (1 + FORCES / 1e-11) + 1e-3 * 5.3e-6 / kS
    return np.concatenate([d, 1e3 * t_r])


def ratio_only(p: dict[str, float]) -> np.ndarray:
    """A relaxation exp(-t kS / mu_m): only the ratio can be read off it."""
    return np.exp(-TIMES * 1e2 * p["cell.kS"] / p["cell.mu_m"])


def _noisy(model, sd: np.ndarray, seed: int) -> Dataset:
    y = model(TRUE) + np.random.default_rng(seed).normal(0.0, sd)
    n = len(FORCES)
    obs = tuple(Observation("D" if i < n else "t_R", i % n, float(v), float(s), i % n)
                for i, (v, s) in enumerate(zip(y, sd, strict=True)))  # fmt: skip
    return Dataset("times", tuple(FORCES), obs)


def test_known_parameters_are_recovered_inside_their_95_percent_intervals() -> None:
    sd = np.concatenate([np.full(4, 0.01), 0.1 * both(TRUE)[4:]])  # D +-0.01, t_R +-10 %
    result = run_estimate(SPACE, _noisy(both, sd, 1), Store(None, both, 8), Method())
    ints = result.fit.intervals
    assert all(ints.identifiable), ints.message
    for i, key in enumerate(SPACE.keys):
        assert ints.lo95[i] <= TRUE[key] <= ints.hi95[i], (key, result.fit.params)
    # tight: kS +-2.6 % and mu_m +-6.2 % (1 sd) measured; both under 10 %
    assert max(ints.sd_log10) < math.log10(1.1)
    assert result.converged and len(result.steps) < Method().max_iterations
    # and the intervals mean what they say: over 40 noise draws the 95 % intervals hold the
    # true values 38 and 39 times (measured), the errors in sd units have rms 0.98; a binomial
    # count below 34 of 40 would have a probability of about 1 % for true 95 % intervals
    hits, z = np.zeros(2), []
    for seed in range(40):
        r = run_estimate(SPACE, _noisy(both, sd, seed), Store(None, both, 8),
                         Method(check_weakest=False))  # fmt: skip
        iv_ = r.fit.intervals
        for i, key in enumerate(SPACE.keys):
            hits[i] += iv_.lo95[i] <= TRUE[key] <= iv_.hi95[i]
            z.append(math.log10(r.fit.params[key] / TRUE[key]) / iv_.sd_log10[i])
    assert np.all(hits >= 34), hits
    assert 0.7 < np.std(z) < 1.3 and abs(np.mean(z)) < 0.5


def test_a_ratio_only_model_is_reported_as_not_separately_identifiable() -> None:
    data = Dataset(
        "times",
        (1e-11,),
        tuple(Observation("D", 0, float(v), 0.01, i) for i, v in enumerate(ratio_only(TRUE))),
    )
    result = run_estimate(SPACE, data, Store(None, ratio_only, 8), Method())
    ints = result.fit.intervals
    assert ints.identifiable == [False, False]
    assert ints.lo95 == [None, None] and ints.sd_log10 == [None, None]  # no interval of 1e30
    assert "not separately identifiable" in ints.message and "only" in ints.message
    (combo,) = ints.combinations
    # the identified combination is mu_m / kS (powers -1 and 1) at its true value 0.0324
    assert combo["powers"] == pytest.approx({"cell.kS": -1.0, "cell.mu_m": 1.0}, abs=0.02)
    assert combo["value"] == pytest.approx(TRUE["cell.mu_m"] / TRUE["cell.kS"], rel=0.05)
    # the direct check along the weakest direction saw a flat model (1.3 measured, what is left
    # of the valley's 1 degree misalignment), where the surrogate alone gave a slope of 47
    check = result.weakest
    assert check["used"] and check["slope_direct"] < 0.05 * check["slope_surrogate"]


def test_the_stopping_rule() -> None:
    assert should_stop(np.array([0.01, -0.02]), np.array([0.02, 0.03]), [True, True])
    assert not should_stop(np.array([0.01, 0.04]), np.array([0.02, 0.03]), [True, True])
    # a parameter the data cannot fix does not hold the loop up
    assert should_stop(np.array([0.01, 3.0]), np.array([0.02, math.inf]), [True, False])
    # stops at the cap when the data are far more precise than the surrogate can follow
    sd = np.concatenate([np.full(4, 1e-9), 1e-9 * both(TRUE)[4:]])
    capped = run_estimate(SPACE, _noisy(both, sd, 1), Store(None, both, 8),
                          Method(max_iterations=2, check_weakest=False))  # fmt: skip
    assert not capped.converged and len(capped.steps) == 2
    assert "max_iterations = 2" in capped.stop_reason
    moves = np.abs(capped.steps[-1].move_log10)
    assert np.any(moves >= np.array(capped.steps[-1].sd_log10))


def test_the_intervals_of_a_linear_model_are_its_exact_covariance() -> None:
    rng = np.random.default_rng(4)
    jac = rng.normal(size=(12, 2))
    r = rng.normal(size=12)
    x = np.array([-5.0, -7.0])
    ints = iv.compute(("a", "b"), x, jac, r, True, np.array([1.0, 2.0]))
    cov = np.linalg.inv(jac.T @ jac)
    assert ints.cov == pytest.approx(cov, rel=1e-10)
    assert ints.sd_log10 == pytest.approx(np.sqrt(np.diag(cov)).tolist(), rel=1e-10)
    assert ints.hi95[0] == pytest.approx(10 ** (x[0] + iv.Z95 * math.sqrt(cov[0, 0])))
    scaled = iv.compute(("a", "b"), x, jac, r, False, np.array([1.0, 2.0]))
    s2 = np.sum(r**2) / (12 - 2)  # no sd given: the residuals' own variance
    assert scaled.cov == pytest.approx(s2 * cov, rel=1e-10)
    singular = iv.compute(("a", "b"), x, np.column_stack([jac[:, 0], 2 * jac[:, 0]]), r, True,
                          np.array([1.0, 1.0]))  # fmt: skip
    assert singular.identifiable == [False, False] and singular.cov is None
    # columns 1 : 2 leave a + 2 b (in log10) fixed: a^0.5 * b, normalised to b's power
    assert singular.combinations[0]["powers"] == pytest.approx({"a": 0.5, "b": 1.0})


def stretch_standin(p: dict[str, float]) -> np.ndarray:
    """Diameters of a stand-in cell under the example's four forces, saturating in F / kS."""
    s = np.array([10, 25, 40, 60]) * 1e-12 / p["cell.kS"] * 1e6  # um
    axial, transverse = 7.8 + 4.0 * np.tanh(0.09 * s), 7.8 - 2.5 * np.tanh(0.07 * s)
    return np.column_stack([axial, transverse]).ravel()


class Counting:
    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, p: dict[str, float]) -> np.ndarray:
        self.calls += 1
        return stretch_standin(p)


def _experiment(tmp: Path, kS: float) -> Path:
    y = stretch_standin({"cell.kS": kS}).reshape(4, 2)
    rows = "\n".join(f"{f},{a:.6f},{b:.6f}" for f, (a, b) in zip((10, 25, 40, 60), y, strict=True))
    header = "# the stand-in's own diameters\nforce_pN,axial_um,transverse_um\n"
    (tmp / "curve.csv").write_text(header + rows + "\n")
    text = (EXAMPLES / "calibration" / "stretch-curve.toml").read_text()
    text = text.replace('base = "../stretch.toml"', f'base = "{EXAMPLES / "stretch.toml"}"')
    path = tmp / "exp.toml"
    path.write_text(text.replace("stretch-curve.csv", "curve.csv"))
    return path


def test_a_second_call_with_the_same_out_makes_no_new_model_calls(tmp_path: Path) -> None:
    exp = load_experiment(_experiment(tmp_path, 5.3e-6))
    out = tmp_path / "out"
    first = Counting()
    result, text = run_calibration(exp, out, first, echo=lambda _l: None)
    assert first.calls == len(result.evaluations) >= 4  # a design of 3, then the refinement
    again = Counting()
    result2, text2 = run_calibration(exp, out, again, echo=lambda _l: None)
    assert again.calls == 0 and result2.model_calls == 0
    assert result2.fit.params == result.fit.params
    saved = json.loads((out / "calibration.json").read_text())
    assert saved["estimate"]["cell.kS"] == pytest.approx(5.3e-6, rel=0.01)
    lo, hi = saved["intervals"]["lo95"]["cell.kS"], saved["intervals"]["hi95"]["cell.kS"]
    assert lo < 5.3e-6 < hi and saved["experiment"]["data"]["kind"] == "static_stretch"
    assert len(saved["evaluations"]) == len(result.evaluations)
    assert "cell.kS = 5.30" in text and "0 new this session" in text2
    assert (out / "summary.txt").read_text() == text2
    residuals = (out / "residuals.csv").read_text().splitlines()
    assert len(residuals) == 9 and residuals[0].startswith("label,quantity,load")
    assert (out / "calibration.png").read_bytes()[:4] == b"\x89PNG"
    # another experiment in the same OUT is refused, not mixed in
    other = load_experiment(_experiment(tmp_path, 8e-6))
    with pytest.raises(ConfigError, match="holds the calibration of another experiment"):
        run_calibration(other, out, Counting(), echo=lambda _l: None)


def test_a_grid_check_reports_each_parameter_s_relative_change(tmp_path: Path) -> None:
    path = _experiment(tmp_path, 5.3e-6)
    path.write_text(path.read_text().replace("levels = 3", "levels = 3\ngrid_check = 6"))
    exp = load_experiment(path)
    assert exp.method.grid_check == 6
    out = tmp_path / "out"

    def finer(p: dict[str, float]) -> np.ndarray:  # a "second resolution" 10 % stiffer
        return stretch_standin({"cell.kS": 1.1 * p["cell.kS"]})

    first = Counting()
    result, text = run_calibration(exp, out, first, echo=lambda _l: None, grid_model=finer)
    saved = json.loads((out / "calibration.json").read_text())
    grid = saved["grid_check"]
    check = json.loads((out / "grid-check" / "calibration.json").read_text())
    # the repeat is a whole calibration of its own at R = n = 6, itself without a grid check
    assert check["experiment"]["resolved_config"]["numerics"]["radius_lattice"] == 6.0
    assert check["experiment"]["resolved_config"]["numerics"]["mesh_frequency"] == 6
    assert check["experiment"]["method"]["grid_check"] == 0 and "grid_check" not in check
    assert grid["estimate"]["cell.kS"] == check["estimate"]["cell.kS"]
    # the finer model fits the same noise-free data at kS / 1.1: a relative change of
    # 1 / 1.1 - 1 = -9.09 %; each noise-free fit recovers its kS to 0.2 % (measured: 0.04 %,
    # the change -9.085 %)
    assert grid["relative_change"]["cell.kS"] == pytest.approx(1 / 1.1 - 1, abs=0.004)
    assert saved["estimate"]["cell.kS"] == pytest.approx(5.3e-6, rel=0.002)
    assert "grid check at R = n = 6 (grid-check/): cell.kS" in text
    assert (out / "summary.txt").read_text() == text
    # a rerun resumes both calibrations: no new model calls
    again = Counting()
    _, text2 = run_calibration(exp, out, again, echo=lambda _l: None, grid_model=again)
    assert again.calls == 0 and "grid check at R = n = 6" in text2
