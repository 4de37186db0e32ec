"""Validate the membrane mechanics and the shape observables against exact results.

Each check prints its measured value, the reference, the relative error and the tolerance.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from typing import Any

import numpy as np

from rbcflow.solver.mesh import Mesh
from rbcflow.solver.shapes import (
    EVANS_FUNG_C,
    RBC_RADIUS,
    ellipsoid_mesh,
    evans_fung_exact,
    rbc_mesh,
    sphere_mesh,
)
from rbcflow.validation.membrane_patch import (
    KALPHA,
    KS,
    check_sls,
    membrane_patch,
    patch_core,
    sls_patch_response,
    trapezoid,
)
from rbcflow.validation.report import exit_status, print_records, record

UM = 1e-6


def _model(mesh: Mesh, **kw: Any):
    from rbcflow.solver.membrane import MembraneModel, MembraneParams

    return MembraneModel(mesh, MembraneParams(**kw))


def _unit_rbc(n: int) -> Mesh:
    # the cell in units of its radius: O(1) numbers for finite differences
    return rbc_mesh(n, radius=1.0, coeffs=tuple(c / RBC_RADIUS for c in EVANS_FUNG_C))


def _random_deformation(x: np.ndarray, rng: np.random.Generator, amp: float) -> np.ndarray:
    # a smooth large deformation (anisotropic stretch + shear) plus vertex noise
    a = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    return x @ a.T + amp * rng.standard_normal(x.shape)


def _fd_gradient_error(model, x: np.ndarray, rng: np.random.Generator, nprobe: int) -> float:
    """max |F_i + dW/dx_i| / max |F| over random vertex components, central differences.

    h = 1e-5 (unit-size mesh): truncation error ~h^2 W''' ~ 1e-10, round-off ~ eps W / h ~ 1e-11,
    both far below the 1e-6 target.
    """
    f, _ = model.elastic_forces(x)
    h = 1e-5
    worst = 0.0
    fmax = np.abs(f).max()
    for i in rng.choice(x.shape[0], size=min(nprobe, x.shape[0]), replace=False):
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += h
            xm[i, c] -= h
            g = (model.energy(xp) - model.energy(xm)) / (2 * h)
            worst = max(worst, abs(f[i, c] + g) / fmax)
    return worst


def check_mesh_shape(quick: bool) -> list[dict]:
    from rbcflow.solver.observables import shape_observables

    ex = evans_fung_exact()
    recs = [
        record(
            "Evans-Fung exact area [um^2] (quadrature) vs 134.1", ex["area"] / UM**2, 134.1, 1e-3
        ),
        record(
            "Evans-Fung exact volume [um^3] (closed form) vs 94.1", ex["volume"] / UM**3, 94.1, 1e-3
        ),
        record("Evans-Fung max thickness [um] vs 2.57", ex["max_thickness"] / UM, 2.57, 2e-3),
    ]
    errs = []
    ns = (4, 8, 16) if quick else (4, 8, 16, 32)
    for n in ns:
        m = rbc_mesh(n)
        obs = shape_observables(m.points, m.triangles)
        ea = abs(obs["area"] / ex["area"] - 1)
        ev = abs(obs["volume"] / ex["volume"] - 1)
        errs.append((n, ea, ev))
        # inscribed mesh: area and volume deficits ~ (edge/curvature radius)^2 ~ 1/n^2; measured
        # coefficients 0.47/n^2 (area) and 0.84/n^2 (volume); tolerances ~1.3x those
        recs.append(
            record(f"mesh n={n} area [um^2]", obs["area"] / UM**2, ex["area"] / UM**2, 0.6 / n**2)
        )
        recs.append(
            record(
                f"mesh n={n} volume [um^3]", obs["volume"] / UM**3, ex["volume"] / UM**3, 1.1 / n**2
            )
        )
        # five-fold symmetry about z makes the in-plane moments isotropic: D is round-off only
        recs.append(record(f"mesh n={n} D at rest (abs)", obs["D"], 0.0, 1e-12, abs_err=True))
    (n0, a0, v0), (n1, a1, v1) = errs[-2], errs[-1]
    order_a = math.log(a0 / a1) / math.log(n1 / n0)
    order_v = math.log(v0 / v1) / math.log(n1 / n0)
    recs.append(record(f"area convergence order n={n0}->{n1}", order_a, 2.0, 0.1))
    recs.append(record(f"volume convergence order n={n0}->{n1}", order_v, 2.0, 0.1))
    return recs


def check_ellipsoids() -> list[dict]:
    from rbcflow.solver.observables import shape_observables

    recs = []
    for axes in ((3.0, 2.0, 1.0), (4.0, 1.0, 1.0)):
        n = 24
        m = ellipsoid_mesh(n, axes)
        obs = shape_observables(m.points, m.triangles)
        d_exact = (axes[0] - axes[1]) / (axes[0] + axes[1])
        # an affine image of the icosahedrally symmetric sphere mesh (isotropic second moments):
        # D is exact up to round-off, the semi-axes carry the 1/n^2 volume deficit of the mesh
        recs.append(record(f"ellipsoid {axes} D", obs["D"], d_exact, 1e-12))
        for k in range(3):
            recs.append(
                record(f"ellipsoid {axes} semi-axis {k}", obs["semi_axes"][k], axes[k], 0.5 / n**2)
            )
    # a non-affine check: the polar-mapped sphere rotated arbitrarily, axes equal
    m = sphere_mesh(16, 2.0)
    rot, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))
    x = m.points @ rot.T + np.array([1.0, -2.0, 0.5])
    obs = shape_observables(x, m.triangles)
    recs.append(record("rotated sphere D (abs)", obs["D"], 0.0, 1e-10, abs_err=True))
    recs.append(record("rotated sphere centroid x", obs["centroid"][0], 1.0, 1e-12))
    return recs


def check_gradients(quick: bool) -> list[dict]:
    rng = np.random.default_rng(12345)
    m = _unit_rbc(4 if quick else 6)
    recs = []
    cases = [
        ("Skalak paper", {"kS": 1.0, "kalpha": 50.0, "kB": 0.0, "skalak_form": "paper"}),
        (
            "Skalak Barthes-Biesel",
            {"kS": 1.0, "kalpha": 50.0, "kB": 0.0, "skalak_form": "barthes-biesel"},
        ),
        ("neo-Hookean", {"kS": 1.0, "kalpha": 0.0, "kB": 0.0, "skalak_form": "neo-hookean"}),
        ("bending", {"kS": 0.0, "kalpha": 0.0, "kB": 1.0}),
    ]
    for name, kw in cases:
        model = _model(m, **kw)
        x = _random_deformation(m.points, rng, 0.03)
        err = _fd_gradient_error(model, x, rng, 20 if quick else 60)
        recs.append(
            record(f"{name}: F = -grad W (central FD), max rel", err, 0.0, 1e-6, abs_err=True)
        )
        f0, e0 = model.elastic_forces(m.points)
        # rest shape is stress free: forces are round-off, relative to the forces of the
        # deformed state
        fdef, edef = model.elastic_forces(x)
        recs.append(
            record(
                f"{name}: |F| at rest / |F| deformed",
                np.abs(f0).max() / np.abs(fdef).max(),
                0.0,
                1e-12,
                abs_err=True,
            )
        )
        fsum = np.abs(fdef.sum(axis=0)).max() / np.abs(fdef).max()
        torque = np.abs(np.cross(x, fdef).sum(axis=0)).max() / (
            np.abs(fdef).max() * np.abs(x).max()
        )
        recs.append(record(f"{name}: |sum F| / max|F|", fsum, 0.0, 1e-12, abs_err=True))
        recs.append(
            record(f"{name}: |sum x x F| / (max|F| max|x|)", torque, 0.0, 1e-12, abs_err=True)
        )
        rot, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        if np.linalg.det(rot) < 0:
            rot[:, 0] *= -1
        e_rig = model.energy(x @ rot.T + rng.standard_normal(3))
        recs.append(record(f"{name}: W after rigid motion / W", e_rig, edef["total"], 1e-12))
    return recs


def check_moduli() -> list[dict]:
    """Small-strain moduli from the energy density of a uniformly strained flat patch.

    Pure shear E = diag(e, -e): w = 2 mu e^2; isotropic E = diag(e, e): w = 2 K e^2 (K = mu +
    lambda). Deformations x = U X with U = sqrt(I + 2E) give the Green strain exactly; the
    symmetric average (w(e) + w(-e))/2 removes the O(e^3) term and a Richardson step over e and
    e/2 the O(e^2) one (2 kalpha/kS e^2 = 1e-6 for pure shear at e = 1e-4), leaving O(e^4) and
    round-off ~ eps/e^2 ~ 1e-8: tolerance 1e-7.
    """
    pts, tri = membrane_patch()
    area = 1.0
    recs = []
    e = 1e-4
    for form, mu_ref, k_ref in (
        ("paper", KS / 3, (KS + 2 * KALPHA) / 3),
        ("barthes-biesel", KS, KS + 2 * KALPHA),
        ("neo-hookean", KS, 3 * KS),
    ):
        core = patch_core(pts, tri, kS=KS, kalpha=KALPHA, kB=0.0, skalak_form=form)
        f = np.empty_like(pts)

        def w(u: np.ndarray, core=core, f=f) -> float:
            return core.elastic_forces(np.ascontiguousarray(pts @ u.T), f)[0] / area

        def stretch(e1: float, e2: float) -> np.ndarray:
            return np.diag([math.sqrt(1 + 2 * e1), math.sqrt(1 + 2 * e2), 1.0])

        def modulus(sign: float, ee: float, w=w, stretch=stretch) -> float:
            return 0.5 * (w(stretch(ee, sign * ee)) + w(stretch(-ee, -sign * ee))) / (2 * ee * ee)

        mu = (4 * modulus(-1.0, e / 2) - modulus(-1.0, e)) / 3
        k = (4 * modulus(1.0, e / 2) - modulus(1.0, e)) / 3
        recs.append(
            record(
                f"{form}: shear modulus [N/m] vs {'kS/3' if form == 'paper' else 'kS'}",
                mu,
                mu_ref,
                1e-7,
            )
        )
        k_name = {"paper": "(kS+2ka)/3", "barthes-biesel": "kS+2ka", "neo-hookean": "3 kS"}[form]
        recs.append(record(f"{form}: area modulus [N/m] vs {k_name}", k, k_ref, 1e-7))
        # the tension from the nodal forces: uniaxial Green strain e along x, force on the right
        # boundary / its length = first Piola tension ~ (lambda + 2 mu) e along x (small strain)
        u = stretch(e, 0.0)
        x = np.ascontiguousarray(pts @ u.T)
        core.elastic_forces(x, f)
        right = np.isclose(pts[:, 0], 1.0)
        tension = -f[right, 0].sum()  # the membrane pulls the right edge back: -F is the load
        lam = k_ref - mu_ref
        # O(e) nonlinearity: tolerance 10 e
        recs.append(
            record(
                f"{form}: uniaxial edge tension / e vs lambda+2mu",
                tension / e,
                lam + 2 * mu_ref,
                10 * e,
            )
        )
    return recs


def check_sphere_bending() -> list[dict]:
    """Bending energy of a sphere with theta0 = 0 (zero spontaneous curvature).

    Per edge theta ~ (centroid spacing) / R; for a near-equilateral triangulation
    sum theta^2 -> 8 pi / sqrt(3), so W_B -> (sqrt(3)/2) kB 8 pi / sqrt(3) = 4 pi kB: this is
    Helfrich (kB/2) int (2H)^2 dA = 8 pi kB plus a Gaussian term with kG = -kB (-4 pi kB by
    Gauss-Bonnet, a topological constant without forces), i.e. the discrete energy density is
    (kB/2)(c1^2 + c2^2). The icosphere is not equilateral: the error falls with n to the
    mesh-irregularity floor (~ 1 %), hence the tolerance 2 %.
    """
    recs = []
    for n in (8, 16):
        m = sphere_mesh(n, 1.0)
        model = _model(m, kS=0.0, kalpha=0.0, kB=1.0)
        model.set_theta0(np.zeros(m.ne))
        _, e = model.elastic_forces(m.points)
        recs.append(
            record(f"sphere n={n} W_B(theta0=0) / kB vs 4 pi", e["bending"], 4 * math.pi, 0.02)
        )
        # radius independence (scale invariance of the bending energy)
        _, e3 = model.elastic_forces(3.0 * m.points)
        recs.append(record(f"sphere n={n} W_B(3R) vs W_B(R)", e3["bending"], e["bending"], 1e-12))
    return recs


def _check_sls_forces() -> list[dict]:
    """Viscous nodal forces by virtual work = -d/dx (A0 tau_v : E(x)) at frozen tau_v (central FD).

    The check runs on a deformed cell: state first advanced one step, then the forces of a second
    step compared to the derivative of the frozen-tension work.
    """
    from rbcflow import _core
    from rbcflow.solver.membrane import MembraneParams

    rng = np.random.default_rng(7)
    m = _unit_rbc(3)
    # reference frame: its stored tension is work-conjugate to the Green strain the probe reads
    p = MembraneParams(kS=1.0, kalpha=0.0, kB=0.0, mu_s=1.0, mu_d=2.0, k_prime_factor=5.0,
                       viscosity_frame="reference")  # fmt: skip
    core = _core.membrane.Membrane(m.points, m.triangles, m.edges, m.edge_opposite, p.to_core())
    x1 = _random_deformation(m.points, rng, 0.02)
    x2 = x1 + 0.01 * rng.standard_normal(x1.shape)
    f = np.zeros_like(x1)
    core.viscous_forces_step(x1, 0.1, f)
    s0 = np.empty(core.viscous_state_size())
    core.get_viscous_state(s0)
    f[:] = 0.0
    core.viscous_forces_step(x2, 0.1, f)
    s1 = np.empty_like(s0)
    core.get_viscous_state(s1)
    st = s1.reshape(-1, 7)
    tau = np.column_stack([st[:, 3] + st[:, 6], st[:, 4], st[:, 5] + st[:, 6]])
    # the kernel's own Green-strain tensor E: a probe membrane records E_prev after one step
    probe_p = replace(p, mu_d=1.0, k_prime_factor=1.0)
    probe = _core.membrane.Membrane(
        m.points, m.triangles, m.edges, m.edge_opposite, probe_p.to_core()
    )
    area0 = m.reference_quantities()["triangle_area"]
    ps = np.empty_like(s0)
    zero = np.zeros_like(x1)

    def work(x: np.ndarray) -> float:
        probe.set_viscous_state(np.zeros_like(s0))
        probe.viscous_forces_step(np.ascontiguousarray(x), 1.0, zero)
        probe.get_viscous_state(ps)
        e = ps.reshape(-1, 7)[:, :3]
        return float(
            np.sum(area0 * (tau[:, 0] * e[:, 0] + 2 * tau[:, 1] * e[:, 1] + tau[:, 2] * e[:, 2]))
        )

    h = 1e-5
    worst = 0.0
    fmax = np.abs(f).max()
    for i in rng.choice(m.nv, size=15, replace=False):
        for c in range(3):
            xp, xm = x2.copy(), x2.copy()
            xp[i, c] += h
            xm[i, c] -= h
            g = (work(xp) - work(xm)) / (2 * h)
            worst = max(worst, abs(f[i, c] + g) / fmax)
    fsum = np.abs(f.sum(axis=0)).max() / fmax
    return [
        record(
            "SLS forces = -A0 tau_v : dE/dx (central FD), max rel", worst, 0.0, 1e-6, abs_err=True
        ),
        record("SLS forces: |sum F| / max|F|", fsum, 0.0, 1e-12, abs_err=True),
    ]


def k_prime_study(
    factors: tuple[float, ...] = (10, 100, 1000, 10000),
    mu_m: tuple[float, ...] = (0.64e-7, 1.59e-7, 3.18e-7),
    kS: float = KS,
) -> list[dict]:
    """Convergence in c = k'/kS of the SLS tension under a constant strain rate at the paper's
    parameters: relative deficit of the time-averaged tension over [0, t_el] against
    Boussinesq-Scriven (which equals tau_M/t_el (1 - exp(-t_el/tau_M)) analytically)."""
    t_el = 1.2e-3 * RBC_RADIUS / kS
    out = []
    for mu in mu_m:
        for c in factors:
            kp = c * kS
            t, tau = sls_patch_response("rate", kp, mu, 1.0, t_el, 4000)
            bs = 2 * mu * 1.0
            mean_def = 1 - float(
                trapezoid(np.concatenate([[0], tau]), np.concatenate([[0], t]))
            ) / (bs * t_el)
            out.append(
                {"mu_m": mu, "c": c, "maxwell_time_over_t_el": mu / kp / t_el,
                 "mean_tension_deficit": mean_def, "deficit_at_t_el": 1 - tau[-1] / bs}
            )  # fmt: skip
    return out


def run_checks(quick: bool = False) -> list[dict]:
    recs: list[dict] = []
    recs += check_mesh_shape(quick)
    recs += check_ellipsoids()
    recs += check_gradients(quick)
    recs += check_moduli()
    recs += check_sphere_bending()
    recs += check_sls()
    recs += _check_sls_forces()
    return recs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the records as JSON")
    parser.add_argument("--quick", action="store_true", help="smaller meshes, fewer probes")
    parser.add_argument(
        "--k-prime-study", action="store_true", help="also print the c = k'/kS study"
    )


def main(args: argparse.Namespace) -> int:
    recs = run_checks(quick=args.quick)
    print_records(
        recs, ["check", "value", "reference", "rel_error", "tolerance", "passed"], args.json,
        "membrane validation",
    )  # fmt: skip
    if args.k_prime_study:
        study = k_prime_study()
        print_records(
            study,
            ["mu_m", "c", "maxwell_time_over_t_el", "mean_tension_deficit", "deficit_at_t_el"],
            args.json, "SLS k' = c kS study (constant strain rate, window [0, t_el])",
        )  # fmt: skip
    return exit_status(recs)
