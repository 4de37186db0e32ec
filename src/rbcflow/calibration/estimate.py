"""The estimate: a weighted least-squares fit of the surrogate to the data, refined by direct
simulations at the optimum until it moves less than its own uncertainty.

1. The coarse design (rbcflow.calibration.design) is simulated and a surrogate
   (rbcflow.calibration.surrogate) fitted to it.
2. The surrogate's observables are fitted to the data by scipy.optimize.least_squares in the
   unit cube of the parameters' logarithms, the residuals weighted by the data's sd (by 1 where
   none is given), from the start value and the best design points.
3. The model is run at the optimum, the run added to the design, the surrogate refitted and the
   fit repeated. The loop stops when every identifiable parameter moved (in log10) less than its
   own 1-sigma uncertainty - the data's (rbcflow.calibration.intervals) and the surrogate's own
   at the optimum, in quadrature - or after ``max_iterations`` direct simulations.

The model is any callable ``model(params: dict[str, float]) -> observables`` (one value per
observation of the data, in its order), or an object with ``batch(sets, stage)``; the real one
is rbcflow.calibration.simulate.SweepModel. Every evaluation is kept (rbcflow.calibration.store)
so a rerun resumes without new simulations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rbcflow.calibration import intervals as iv
from rbcflow.calibration.data import Dataset
from rbcflow.calibration.design import design
from rbcflow.calibration.parameters import Space
from rbcflow.calibration.store import Evaluation, Store
from rbcflow.calibration.surrogate import Surrogate
from rbcflow.errors import RbcflowError

JAC_STEP = 1e-4  # the Jacobian's finite-difference step, in the unit cube


class CalibrationError(RbcflowError):
    """The calibration cannot go on: too few runs succeeded to fit a surrogate."""


@dataclass
class Fit:
    """The least-squares optimum on one surrogate."""

    u: np.ndarray
    params: dict[str, float]
    predicted: np.ndarray  # the surrogate's observables there
    residuals: np.ndarray  # weighted
    intervals: iv.Intervals
    jacobian: np.ndarray  # (n, p): d weighted residual / d log10 p at u
    surrogate_sd: np.ndarray  # (p,) the surrogate's own uncertainty mapped to log10 p
    at_bound: list[str]

    def total_sd(self) -> np.ndarray:
        data = np.array([math.inf if s is None else s for s in self.intervals.sd_log10])
        return np.sqrt(data**2 + self.surrogate_sd**2)


@dataclass
class Step:
    """One direct simulation at the optimum: where, how far the estimate moved, the sd."""

    params: dict[str, float]
    surrogate_error: list[float]  # surrogate minus simulation at the new point, per observable
    move_log10: list[float]
    sd_log10: list[float]


@dataclass
class Result:
    space: Space
    data: Dataset
    fit: Fit
    evaluations: list[Evaluation]
    design_u: np.ndarray
    steps: list[Step] = field(default_factory=list)
    converged: bool = False
    stop_reason: str = ""
    bootstrap: dict[str, Any] | None = None
    model_calls: int = 0
    weakest: dict[str, Any] | None = None


def weights(data: Dataset) -> np.ndarray:
    return 1.0 / data.sd if data.sd_given else np.ones(len(data.observations))


def _residuals(sur: Surrogate, u: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    return (sur(u) - y) * w


def jacobian(f: Callable[[np.ndarray], np.ndarray], u: np.ndarray) -> np.ndarray:
    """Central differences of f in the unit cube (one-sided at a bound), shape (n, p)."""
    cols = []
    for i in range(len(u)):
        hi, lo = u.copy(), u.copy()
        hi[i] = min(1.0, u[i] + JAC_STEP)
        lo[i] = max(0.0, u[i] - JAC_STEP)
        cols.append((f(hi) - f(lo)) / (hi[i] - lo[i]))
    return np.column_stack(cols)


def fit_surrogate(
    space: Space, sur: Surrogate, data: Dataset, starts: list[np.ndarray], rows: np.ndarray
) -> Fit:
    """The weighted least-squares optimum of the surrogate against the data (``rows``: the
    observations used; all but a bootstrap's)."""
    from scipy.optimize import least_squares

    w = weights(data)[rows]

    def fun(u: np.ndarray) -> np.ndarray:
        return _residuals(sur, u, data.values, weights(data))[rows]

    best = None
    for u0 in starts:
        res = least_squares(
            fun,
            np.clip(u0, 0, 1),
            bounds=(0.0, 1.0),
            x_scale=1.0,
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        )
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    u = best.x
    decades = space.decades()
    jac = jacobian(fun, u) / decades[None, :]  # d r / d log10 p
    x = np.log10([space.from_unit(u)[k] for k in space.keys])
    ints = iv.compute(space.keys, x, jac, fun(u), data.sd_given, decades)
    # the surrogate's own uncertainty at u, carried to the parameters by the fit's linear map
    s_sd = sur.sd(u)[rows] * w
    pinv = np.linalg.pinv(jac, rcond=iv.RCOND)
    sur_sd = np.sqrt((pinv**2) @ (s_sd**2))
    edge = [k for k, v in zip(space.keys, u, strict=True) if v < 1e-6 or v > 1 - 1e-6]
    return Fit(u, space.from_unit(u), sur(u), fun(u), ints, jac, sur_sd, edge)


def _surrogate(evals: list[Evaluation], space: Space) -> Surrogate:
    ok = [e for e in evals if np.all(np.isfinite(e.values))]
    if len(ok) < space.dim + 1:
        raise CalibrationError(
            f"only {len(ok)} of {len(evals)} parameter sets gave every observable (a run failed "
            f"or its fit did not converge); at least {space.dim + 1} are needed: see the runs' "
            "logs under OUT/runs/"
        )
    u = np.array([space.to_unit(e.params) for e in ok])
    return Surrogate.build(u, np.array([e.values for e in ok]))


def _starts(space: Space, sur: Surrogate, data: Dataset, k: int = 3) -> list[np.ndarray]:
    w = weights(data)
    cost = np.sum(((sur.y - data.values[None, :]) * w[None, :]) ** 2, axis=1)
    best = [sur.u[i] for i in np.argsort(cost)[:k]]
    return [space.start_unit(), *best]


def should_stop(move: np.ndarray, sd: np.ndarray, identifiable: list[bool]) -> bool:
    """The stopping rule: every identifiable parameter moved less than its own 1-sigma."""
    checks = [abs(m) < s for m, s, ok in zip(move, sd, identifiable, strict=True) if ok]
    return all(checks)


def run_estimate(space: Space, data: Dataset, store: Store, method: Any) -> Result:
    """The design, the surrogate, the fit and its refinement (the module's docstring).

    The surrogate is built from the evaluations this sequence asked for (the design, then each
    refinement), never from whatever else the store holds, so a rerun retraces the same steps."""
    all_rows = np.arange(len(data.observations))
    u_design = design(space.dim, method.levels, method.max_points, method.seed)
    used = store.evaluate([space.from_unit(u) for u in u_design], "design")
    sur = _surrogate(used, space)
    fit = fit_surrogate(space, sur, data, _starts(space, sur, data), all_rows)
    result = Result(space, data, fit, used, u_design)
    for k in range(1, method.max_iterations + 1):
        before = sur(fit.u)
        new = store.evaluate([fit.params], f"refine-{k:02d}")[0]
        if all(e is not new for e in used):
            used.append(new)
        sur = _surrogate(used, space)
        new_fit = fit_surrogate(space, sur, data, [fit.u, *_starts(space, sur, data)], all_rows)
        move = np.log10([new_fit.params[p] / fit.params[p] for p in space.keys])
        sd = new_fit.total_sd()
        error = list(before - np.asarray(new.values))
        result.steps.append(Step(new.params, error, list(move), list(sd)))
        fit = new_fit
        if should_stop(move, sd, fit.intervals.identifiable):
            result.converged = True
            result.stop_reason = (
                f"after {k} direct simulation(s) the estimate moved less than its 1-sigma "
                "uncertainty"
            )
            break
    else:
        result.stop_reason = (
            f"stopped at method.max_iterations = {method.max_iterations}: the estimate still "
            "moved more than its 1-sigma uncertainty"
        )
    if method.check_weakest:
        result.weakest = check_weakest(space, data, store, fit, used)
    result.fit, result.evaluations, result.model_calls = fit, used, store.model_calls
    if method.bootstrap:
        result.bootstrap = bootstrap(space, sur, data, fit, method.bootstrap, method.seed)
    return result


def check_weakest(
    space: Space, data: Dataset, store: Store, fit: Fit, used: list[Evaluation]
) -> dict[str, Any]:
    """Check the fit's least constrained direction with one direct simulation.

    The surrogate's slope along the direction the data constrain least is partly its own
    interpolation error (an RBF is not exactly constant along a valley of the model). So the
    model is run once more, from the direct simulation nearest to the optimum, one sd along that
    direction (at least 0.02 and at most a quarter of the bounds' extent, in log10), and the
    Jacobian's slope along it replaced by that finite difference; ``fit.intervals`` are
    recomputed with it (a ratio-only model then gives exactly zero: not identifiable)."""
    ints, decades = fit.intervals, space.decades()
    jac = fit.jacobian
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    v = vt[-1]
    sd_v = ints.scale / s[-1] if s[-1] > 0 else math.inf
    extent = float(np.abs(v) @ decades)
    delta = min(max(sd_v, 0.02), 0.25 * extent)
    ok = [e for e in used if np.all(np.isfinite(e.values))]
    base = min(ok, key=lambda e: float(np.linalg.norm(space.to_unit(e.params) - fit.u)))
    u0 = space.to_unit(base.params)
    for sign in (1.0, -1.0):
        u1 = u0 + sign * delta * v / decades
        if np.all((u1 >= 0) & (u1 <= 1)):
            break
    u1 = np.clip(u1, 0.0, 1.0)
    step = float(np.dot((u1 - u0) * decades, v))
    new = store.evaluate([space.from_unit(u1)], "check")[0]
    if all(e is not new for e in used):
        used.append(new)
    w = weights(data)
    if not (np.all(np.isfinite(new.values)) and abs(step) > 0):
        return {"params": new.params, "used": False, "reason": "the check run failed"}
    slope = (np.asarray(new.values) - np.asarray(base.values)) * w / step
    jac2 = jac + np.outer(slope - jac @ v, v)
    x = np.log10([fit.params[k] for k in space.keys])
    fit.jacobian = jac2
    fit.intervals = iv.compute(space.keys, x, jac2, fit.residuals, data.sd_given, decades)
    return {
        "params": new.params,
        "from": base.params,
        "direction": v.tolist(),
        "step_log10": step,
        "slope_surrogate": float(np.linalg.norm(jac @ v)),
        "slope_direct": float(np.linalg.norm(slope)),
        "used": True,
    }


def bootstrap(space: Space, sur: Surrogate, data: Dataset, fit: Fit, n: int, seed: int) -> dict:
    """Percentile 95 % intervals from refits on ``n`` resamples (with replacement) of the
    data's rows (a row: one force, one time, or one summary number), on the final surrogate."""
    rng = np.random.default_rng(seed)
    groups = data.groups
    ids = np.unique(groups)
    xs = []
    for _ in range(n):
        pick = rng.choice(ids, size=len(ids), replace=True)
        rows = np.concatenate([np.flatnonzero(groups == g) for g in pick])
        f = fit_surrogate(space, sur, data, [fit.u], rows)
        xs.append(np.log10([f.params[k] for k in space.keys]))
    arr = np.array(xs)
    lo, hi = np.percentile(arr, [2.5, 97.5], axis=0)
    return {
        "resamples": n,
        "lo95": {k: float(10**v) for k, v in zip(space.keys, lo, strict=True)},
        "hi95": {k: float(10**v) for k, v in zip(space.keys, hi, strict=True)},
        "sd_log10": {k: float(v) for k, v in zip(space.keys, arr.std(axis=0), strict=True)},
    }
