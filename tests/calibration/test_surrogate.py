"""The surrogate step: the RBF interpolant in the parameters' log cube and its leave-one-out
error as its own uncertainty; the design it is built on."""

from __future__ import annotations

import numpy as np
import pytest

from rbcflow.calibration.design import design, grid_design, sobol_design
from rbcflow.calibration.surrogate import Surrogate

RNG = np.random.default_rng(0)
PROBE = RNG.random((400, 2))  # points of the cube away from the design


def smooth(u: np.ndarray) -> np.ndarray:
    """Two observables: a smooth nonlinear one (values 1 to 2) and a linear one."""
    return np.column_stack(
        [np.exp(0.5 * u[:, 0]) * (1 + 0.3 * u[:, 1] ** 2), 2 * u[:, 0] - 3 * u[:, 1] + 1]
    )


def test_rbf_reproduces_a_smooth_function_and_a_linear_one_exactly() -> None:
    u = grid_design(2, 5)
    sur = Surrogate.build(u, smooth(u))
    err = np.abs(sur(PROBE) - smooth(PROBE))
    # measured: 0.55 % relative on the nonlinear observable (max abs 9.1e-3 on values ~1-2);
    # the thin-plate spline carries a linear polynomial, so the linear one is exact (~1e-15)
    assert np.max(err[:, 0] / smooth(PROBE)[:, 0]) < 0.01
    assert np.max(err[:, 1]) < 1e-10
    # an interpolant: exact at the design points, where its own uncertainty is 0
    assert np.max(np.abs(sur(u) - smooth(u))) < 1e-12
    assert np.all(sur.sd(u[7]) == 0.0)
    # fewer points, larger error: 3 x 3 gives 2.4e-2 against 9.1e-3 for 5 x 5
    u3 = grid_design(2, 3)
    err3 = np.abs(Surrogate.build(u3, smooth(u3))(PROBE) - smooth(PROBE))
    assert np.max(err3[:, 0]) > 2 * np.max(err[:, 0])


def test_the_leave_one_out_error_is_an_honest_uncertainty() -> None:
    u = grid_design(2, 5)
    sur = Surrogate.build(u, smooth(u))
    # each e_i is what the interpolant without point i gets wrong at point i
    i = 12  # the centre
    keep = np.arange(len(u)) != i
    alone = Surrogate.build(u[keep], smooth(u[keep]))
    assert sur.loo[i] == pytest.approx(alone(u[i]) - smooth(u[i : i + 1])[0], abs=1e-12)
    # linear: nothing to get wrong
    assert np.max(np.abs(sur.loo[:, 1])) < 1e-10
    # nonlinear: the LOO rms (1.26e-2 measured) bounds the true error off the design (9.1e-3)
    true = np.abs(sur(PROBE) - smooth(PROBE))[:, 0]
    assert sur.loo_rms[0] >= np.max(true)
    # and the local sd covers the true error within 2 sd at >= 90 % of the probes (96 % measured)
    sd = np.array([sur.sd(x)[0] for x in PROBE])
    assert np.mean(true <= 2 * sd) >= 0.90


def test_designs_hold_the_corners_and_are_deterministic() -> None:
    g = design(2, 3, 25, 0)
    assert g.shape == (9, 2) and {tuple(c) for c in grid_design(2, 2)} <= {tuple(p) for p in g}
    s = design(4, 3, 20, 7)  # 81 grid points > 20: corners, centre, Sobol
    assert s.shape == (20, 4)
    assert {tuple(c) for c in grid_design(4, 2)} <= {tuple(p) for p in s}
    assert np.all((s >= 0) & (s <= 1))
    assert np.array_equal(s, sobol_design(4, 20, 7))  # the same points on a rerun
