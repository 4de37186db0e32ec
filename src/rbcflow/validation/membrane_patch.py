"""Membrane checks on a flat patch of triangles: the Standard Linear Solid membrane viscosity
against its exact step-strain and constant-rate responses, its forces against the virtual work,
and the k' convergence study. The patch helpers also serve the elastic-moduli check
(rbcflow.validation.membrane).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rbcflow.validation.report import record

# Paper moduli (SI): kS, kalpha = 50 kS, kB
KS, KALPHA, KB = 5.3e-6, 50 * 5.3e-6, 2e-19


def membrane_patch(nx: int = 6, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A flat jittered, randomly split square patch in z = 0 (triangles of many orientations)."""
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 1.0, nx + 1)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    inner = (xx.ravel() > 0) & (xx.ravel() < 1) & (yy.ravel() > 0) & (yy.ravel() < 1)
    pts[inner, :2] += 0.2 / nx * rng.uniform(-1, 1, (inner.sum(), 2))
    tris = []
    for i in range(nx):
        for j in range(nx):
            a, b, c, d = (
                i * (nx + 1) + j,
                (i + 1) * (nx + 1) + j,
                (i + 1) * (nx + 1) + j + 1,
                i * (nx + 1) + j + 1,
            )
            tris += [(a, b, c), (a, c, d)] if rng.random() < 0.5 else [(a, b, d), (b, c, d)]
    return pts, np.array(tris, dtype=np.int32)


def patch_core(pts: np.ndarray, tri: np.ndarray, **kw: Any):
    """The C++ membrane on an open patch (no bending edges: the flat patch has no curvature)."""
    from rbcflow import _core
    from rbcflow.solver.membrane import MembraneParams

    p = MembraneParams(**kw).to_core()
    empty = np.zeros((0, 2), dtype=np.int32)
    return _core.membrane.Membrane(pts, tri, empty, empty, p)


def sls_patch_response(
    history: str, k_prime: float, mu: float, rate_or_strain: float, t_end: float, nsteps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Drive a flat patch through a uniform deviatoric Green-strain history E = diag(e, -e)(t).

    The law in the reference frame (cell.viscosity_frame = "reference"), whose stored tension is
    the Maxwell branch of that strain history; the current frame is checked by viscous_power.
    Returns times and the viscous deviatoric tension T_xx of triangle 0 (all are equal) in the
    triangle's frame, rotated to the patch frame (T_dev is a tensor; we compare its invariant
    sqrt(T:T/2)).
    """
    pts, tri = membrane_patch(3)
    core = patch_core(
        pts, tri, kS=k_prime, kalpha=0.0, kB=0.0, mu_s=mu, mu_d=mu, k_prime_factor=1.0,
        viscosity_frame="reference",
    )  # fmt: skip
    dt = t_end / nsteps
    f = np.zeros_like(pts)
    s = np.empty(core.viscous_state_size())
    ts, tau = [], []
    for k in range(1, nsteps + 1):
        t = k * dt
        e = rate_or_strain * t if history == "rate" else rate_or_strain
        u = np.diag([math.sqrt(1 + 2 * e), math.sqrt(1 - 2 * e), 1.0])
        f[:] = 0.0
        core.viscous_forces_step(np.ascontiguousarray(pts @ u.T), dt, f)
        core.get_viscous_state(s)
        st = s.reshape(-1, 7)
        ts.append(t)
        tau.append(float(np.sqrt(st[0, 3] ** 2 + st[0, 4] ** 2)))  # |T_dev| of a traceless 2x2
    return np.array(ts), np.array(tau)


def check_sls() -> list[dict]:
    """SLS Maxwell branch against its analytic solution, and the k' -> oo limit (reference
    frame), and the current frame's (the default's) viscous power against Boussinesq-Scriven.

    Under E_dev = diag(e, -e)(t) the Maxwell branch gives |T_dev| (the norm sqrt(T_xx^2 + T_xy^2)
    of the traceless tension):
      step e0 at t = 0+:     2 k' e0 exp(-t k'/mu)
      constant rate edot:   2 mu edot (1 - exp(-t k'/mu))
    Backward Euler has a first-order error ~ (k' dt / mu) / 2 per unit time constant; with
    k' dt / mu = 1e-3 the tolerance 2e-3 covers it. Boussinesq-Scriven: |tau| = 2 mu edot.
    """
    recs = []
    kp, mu = 1.0, 1.0  # Maxwell time mu/k' = 1
    t, tau = sls_patch_response("step", kp, mu, 1e-3, 3.0, 3000)
    # the step is applied in the first interval dt: compare from the end of it
    ref = 2 * kp * 1e-3 * np.exp(-(t - t[0]) * kp / mu)
    i = np.searchsorted(t, 1.0)
    recs.append(
        record("SLS step strain: |T_dev|(t=1) vs 2 k' e0 exp(-t k'/mu)", tau[i], ref[i], 2e-3)
    )
    recs.append(record("SLS step strain: |T_dev|(t=3)", tau[-1], ref[-1], 4e-3))
    t, tau = sls_patch_response("rate", kp, mu, 1e-3, 3.0, 3000)
    ref = 2 * mu * 1e-3 * (1 - np.exp(-t * kp / mu))
    recs.append(record("SLS constant rate: |T_dev|(t=0.5) vs 2 mu edot (1 - exp(-t k'/mu))",
                     tau[np.searchsorted(t, 0.5)], ref[np.searchsorted(t, 0.5)], 2e-3))  # fmt: skip
    recs.append(record("SLS constant rate: |T_dev|(t=3)", tau[-1], ref[-1], 2e-3))
    # k' -> oo at fixed dt: backward Euler gives 2 mu edot / (1 + mu/(k' dt)), 2e-7 off here
    t, tau = sls_patch_response("rate", 1e9, mu, 1e-3, 1.0, 200)
    recs.append(
        record(
            "SLS k'->oo: |tau_v| vs Boussinesq-Scriven 2 mu_s edot", tau[-1], 2 * mu * 1e-3, 1e-6
        )
    )
    # The default (current) frame in its viscous limit on a patch stretched by 2 (area kept):
    # the Boussinesq-Scriven power for a rate along the stretch and for dilation (mu_d = 2 mu_s).
    for mode, mu_d in (("extension", 1.0), ("dilation", 2.0)):
        r = viscous_power("current", 2.0, mode, mu_s=1.0, mu_d=mu_d)
        recs.append(record(f"SLS current frame, stretch 2, {mode}: power vs Boussinesq-Scriven",
                           r["measured"], r["analytic"], 1e-4))  # fmt: skip
    return recs


def trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


# --- The frame of the viscous law: dissipation on a pre-stretched patch -----------------------

# Rate modes of viscous_power: the current surface's rate of deformation D (2x2, in the patch's
# xy axes, the pre-stretch along x), per unit rate g.
RATE_MODES = {
    "shear": np.array([[0.0, 0.5], [0.5, 0.0]]),  # pure shear on the stretch's principal axes
    "extension": np.array([[0.5, 0.0], [0.0, -0.5]]),  # the same rate turned by 45 degrees
    "dilation": np.array([[0.5, 0.0], [0.0, 0.5]]),  # area rate tr D = g
}


def _sym_expm(d: np.ndarray, t: float) -> np.ndarray:
    w, q = np.linalg.eigh(d)
    return (q * np.exp(t * w)) @ q.T


def viscous_power(
    frame: str,
    stretch: float,
    mode: str,
    *,
    lateral: str = "area",
    mu_s: float = 1.0,
    mu_d: float = 1.0,
    rate: float = 1e-3,
    k_prime: float = 1e5,
    dt: float = 1e-3,
    nsteps: int = 10,
    nx: int = 4,
) -> dict[str, float]:
    """Viscous power of a patch held at a uniaxial pre-stretch and then deformed at a small rate.

    The patch (reference: membrane_patch(nx), in z = 0, unit square) is pre-stretched by
    F0 = diag(stretch, 1/stretch) (lateral = "area": area kept, as for the nearly
    area-incompressible cell) or diag(stretch, 1) (lateral = "free"), then moved by
    x(t) = exp(t g D) F0 X with D = RATE_MODES[mode] (no spin), a uniform current rate of
    deformation g D. The SLS state starts relaxed at F0; with k' = k_prime and mu ~ 1 the Maxwell
    time mu/k' is many times below dt, so after nsteps the branch sits in its viscous limit.
    Measured: P = -sum_k F_k . v_k with v_k = g D x_k at the last step. Analytic, for a viscous
    tension sigma_v = mu_s (2 D - tr D I) + mu_d tr D I of the current surface of area A:
    P = sigma_v : D A = (2 mu_s D_dev : D_dev + mu_d (tr D)^2) A. Returns both, their ratio, and
    the reference-frame law's own prediction of its power (A0 tau : Edot with Edot = F^T D F),
    so that the measurement itself is checked for that law too.
    """
    pts, tri = membrane_patch(nx)
    lam_y = 1.0 / stretch if lateral == "area" else 1.0
    f0 = np.diag([stretch, lam_y, 1.0])
    d2 = rate * RATE_MODES[mode]
    d3 = np.zeros((3, 3))
    d3[:2, :2] = d2
    core = patch_core(
        pts, tri, kS=1.0, kalpha=0.0, kB=0.0, mu_s=mu_s, mu_d=mu_d, k_prime_factor=k_prime,
        viscosity_frame=frame,
    )  # fmt: skip
    f = np.zeros_like(pts)
    core.viscous_forces_step(np.ascontiguousarray(pts @ f0.T), dt, f)  # sets E_prev = E(F0)
    s = np.empty(core.viscous_state_size())
    core.get_viscous_state(s)
    s.reshape(-1, 7)[:, 3:] = 0.0  # relaxed at F0
    core.set_viscous_state(s)
    for n in range(1, nsteps + 1):
        fn = _sym_expm(d3, n * dt) @ f0
        x = np.ascontiguousarray(pts @ fn.T)
        f[:] = 0.0
        core.viscous_forces_step(x, dt, f)
    v = x @ d3.T
    measured = -float(np.sum(f * v))
    area0 = 1.0  # the unit square
    fn2 = fn[:2, :2]
    area = area0 * float(np.linalg.det(fn2))
    tr = float(np.trace(d2))
    dev = d2 - 0.5 * tr * np.eye(2)
    analytic = (2.0 * mu_s * float(np.sum(dev * dev)) + mu_d * tr * tr) * area
    ed = fn2.T @ d2 @ fn2  # Green-strain rate
    tre = float(np.trace(ed))
    ede = ed - 0.5 * tre * np.eye(2)
    reference_law = (2.0 * mu_s * float(np.sum(ede * ede)) + mu_d * tre * tre) * area0
    return {
        "measured": measured,
        "analytic": analytic,
        "ratio": measured / analytic if analytic else float("nan"),
        "reference_law": reference_law,
    }
