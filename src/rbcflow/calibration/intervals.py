"""Confidence intervals of a calibration's estimate, and what the data cannot identify.

At the optimum x (log10 of the parameters) the weighted residuals r = (model - data) / sd have
the Jacobian J = dr/dx; the covariance of x is s^2 (J^T J)^-1 = s^2 (J^T W J)^-1 in the
unweighted Jacobian's terms, with s^2 = 1 where the data's sd is given and the residuals' own
variance RSS / (n - p) where it is not. It is computed from the singular value decomposition J = U
S V^T: along each right singular vector v_k the estimate's sd is s / S_k. A direction along which
that sd exceeds the bounds' extent (or S_k is numerically zero) is one the data do not fix
within the bounds: the parameters that move along it are reported as not separately identifiable,
with the combinations that are (sum_i v_ki log10 p_i: a ratio or a product of powers), never as
an interval of 1e30.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Z95 = 1.959963984540054  # the two-sided 95 % point of the normal distribution
RCOND = 1e-10  # singular values below this times the largest count as zero
INVOLVED = 0.2  # a parameter is part of an unidentified direction above this weight


@dataclass
class Intervals:
    """sd and 95 % intervals of each parameter (None where it is not identifiable)."""

    keys: tuple[str, ...]
    x: np.ndarray  # log10 of the estimate
    cov: np.ndarray | None  # covariance of x where every direction is identified
    sd_log10: list[float | None]
    lo95: list[float | None]  # SI
    hi95: list[float | None]
    identifiable: list[bool]
    combinations: list[dict[str, Any]] = field(default_factory=list)
    message: str = ""
    scale: float = 1.0  # s: 1, or the residuals' own rms (data sd not given)
    chi2_dof: float = math.nan
    condition: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "sd_log10": dict(zip(self.keys, self.sd_log10, strict=True)),
            "lo95": dict(zip(self.keys, self.lo95, strict=True)),
            "hi95": dict(zip(self.keys, self.hi95, strict=True)),
            "identifiable": dict(zip(self.keys, self.identifiable, strict=True)),
            "covariance_log10": None if self.cov is None else self.cov.tolist(),
            "identified_combinations": self.combinations,
            "message": self.message,
            "sd_scale": self.scale,
            "chi2_per_dof": self.chi2_dof,
            "condition_number": self.condition,
        }


def _combination(keys: tuple[str, ...], v: np.ndarray, x: np.ndarray, sd: float) -> dict:
    """A direction v as a product of powers: prod p_i^(v_i / v_j), j its largest entry."""
    j = int(np.argmax(np.abs(v)))
    w = v / v[j]
    terms = [(k, float(c)) for k, c in zip(keys, w, strict=True) if abs(c) > 1e-3]
    text = " * ".join(f"{k}^{c:.3g}" if abs(c - 1) > 1e-3 else k for k, c in terms)
    value = float(np.dot(w, x))
    return {
        "combination": text,
        "powers": dict(terms),
        "log10_value": value,
        "value": 10.0**value,
        "sd_log10": sd / abs(v[j]),
    }


def compute(
    keys: tuple[str, ...],
    x: np.ndarray,
    jac: np.ndarray,
    residuals: np.ndarray,
    sd_given: bool,
    decades: np.ndarray,
) -> Intervals:
    """The intervals from the weighted Jacobian ``jac`` (n, p) = d r / d log10 p at ``x``.

    ``decades``: the bounds' widths log10(hi / lo), what "fixed within the bounds" means."""
    n, p = jac.shape
    rss = float(np.sum(residuals**2))
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    smax = float(s[0]) if len(s) else 0.0
    tiny = s <= RCOND * max(smax, np.finfo(float).tiny)
    dof = n - p
    scale = 1.0 if sd_given else (math.sqrt(rss / dof) if dof > 0 else math.nan)
    with np.errstate(divide="ignore"):
        sd_dir = np.where(tiny, np.inf, scale / np.where(tiny, 1.0, s))
    extent = np.abs(vt) @ decades  # the bounds' extent along each direction
    free = ~np.isfinite(sd_dir) | (sd_dir > extent)
    identifiable = [bool(not np.any(free & (np.abs(vt[:, i]) > INVOLVED))) for i in range(p)]
    cond = float(smax / s[-1]) if len(s) and s[-1] > 0 else math.inf
    chi2 = rss / dof if (sd_given and dof > 0) else math.nan
    out = Intervals(
        keys, x, None, [], [], [], identifiable, scale=scale, chi2_dof=chi2, condition=cond
    )
    if not np.any(free):
        cov = (vt.T * sd_dir**2) @ vt
        out.cov = cov
    for i in range(p):
        if not identifiable[i]:
            out.sd_log10.append(None)
            out.lo95.append(None)
            out.hi95.append(None)
            continue
        var = float(np.sum((vt[:, i] * np.where(free, 0.0, sd_dir)) ** 2))
        sd = math.sqrt(var)
        out.sd_log10.append(sd)
        out.lo95.append(10.0 ** (x[i] - Z95 * sd))
        out.hi95.append(10.0 ** (x[i] + Z95 * sd))
    if np.any(free):
        out.combinations = [
            _combination(keys, vt[k], x, float(sd_dir[k])) for k in range(len(s)) if not free[k]
        ]
        out.message = _message(keys, identifiable, out.combinations, vt, free, sd_dir, cond)
    return out


def _message(keys, identifiable, combos, vt, free, sd_dir, cond) -> str:
    bad = [k for k, ok in zip(keys, identifiable, strict=True) if not ok]
    what = " and ".join(bad)
    head = (
        f"{what} {'is' if len(bad) == 1 else 'are'} not "
        f"{'identifiable' if len(bad) == 1 else 'separately identifiable'} from these data"
    )
    spreads = ", ".join(
        "unbounded" if not np.isfinite(sd) else f"{sd:.3g} decades"
        for sd, f in zip(sd_dir, free, strict=True)
        if f
    )
    tail = f" (the Jacobian's condition number is {cond:.3g}; 1-sigma along the free direction: "
    tail += f"{spreads}, wider than the bounds)"
    if combos:
        only = "; ".join(
            f"{c['combination']} = {c['value']:.4g} (sd {c['sd_log10']:.3g} in log10)"
            for c in combos
        )
        return f"{head}: only {only} is identified{tail}"
    return f"{head}: they do not change the observables within the bounds{tail}"
