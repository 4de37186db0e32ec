"""The surrogate of a calibration: each simulated observable interpolated over the parameters.

An RBF interpolant (scipy.interpolate.RBFInterpolator, thin-plate spline with a linear
polynomial, so a linear dependence is reproduced exactly) in the unit cube of the parameters'
logarithms, all observables at once. Its uncertainty is its own leave-one-out error: the
interpolant refitted without design point i predicts point i with error e_i. At a parameter
point u the surrogate's sd of each observable is the inverse-distance mean of |e_i| over the
design, scaled by how far u is from its nearest design point relative to that point's own
distance to its nearest neighbour (0 at a design point, where the interpolant is exact, the
leave-one-out scale between them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KERNEL = "thin_plate_spline"


def _fit(u: np.ndarray, y: np.ndarray):
    from scipy.interpolate import RBFInterpolator

    degree = 1 if len(u) >= u.shape[1] + 1 else 0
    return RBFInterpolator(u, y, kernel=KERNEL, degree=degree)


@dataclass
class Surrogate:
    """An interpolant of y (n points, m observables) over u (n points, d parameters)."""

    u: np.ndarray
    y: np.ndarray
    loo: np.ndarray  # (n, m): leave-one-out error of each point and observable
    spacing: np.ndarray  # (n,): each design point's distance to its nearest neighbour

    @classmethod
    def build(cls, u: np.ndarray, y: np.ndarray) -> Surrogate:
        u = np.atleast_2d(np.asarray(u, dtype=float))
        y = np.asarray(y, dtype=float).reshape(len(u), -1)
        if len(u) < 2:
            raise ValueError("a surrogate needs at least two design points")
        obj = cls(u, y, np.zeros_like(y), np.zeros(len(u)))
        obj._interp = _fit(u, y)
        obj.loo = leave_one_out(u, y)
        dist = np.linalg.norm(u[:, None, :] - u[None, :, :], axis=-1)
        np.fill_diagonal(dist, np.inf)
        obj.spacing = dist.min(axis=1)
        return obj

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """The surrogate's observables at one point u (d,) -> (m,), or many (k, d) -> (k, m)."""
        u = np.asarray(u, dtype=float)
        out = self._interp(np.atleast_2d(u))
        return out[0] if u.ndim == 1 else out

    def sd(self, u: np.ndarray) -> np.ndarray:
        """The surrogate's own uncertainty of each observable at one point u, shape (m,)."""
        d = np.linalg.norm(self.u - np.asarray(u, dtype=float)[None, :], axis=1)
        nearest = int(np.argmin(d))
        if d[nearest] == 0.0:
            return np.zeros(self.y.shape[1])
        w = 1.0 / d**2
        scale = np.sum(w[:, None] * np.abs(self.loo), axis=0) / np.sum(w)
        return scale * min(1.0, d[nearest] / self.spacing[nearest])

    @property
    def loo_rms(self) -> np.ndarray:
        """The root mean square leave-one-out error of each observable, shape (m,)."""
        return np.sqrt(np.mean(self.loo**2, axis=0))


def leave_one_out(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """e_i = (interpolant without point i)(u_i) - y_i for every design point, shape (n, m).

    A point whose removal leaves too few points for an interpolant gets NaN."""
    n = len(u)
    err = np.full_like(y, np.nan)
    for i in range(n):
        keep = np.arange(n) != i
        if keep.sum() < u.shape[1] + 1:
            continue
        try:
            err[i] = _fit(u[keep], y[keep])(u[i : i + 1])[0] - y[i]
        except (np.linalg.LinAlgError, ValueError):
            continue
    return np.nan_to_num(err, nan=float(np.nanmax(np.abs(err))) if np.isfinite(err).any() else 0)
