"""Membrane mechanics of one cell: Skalak elasticity, dihedral bending, SLS membrane viscosity.

The C++ object (``MembraneModel.core``, a ``rbcflow._core.membrane.Membrane``) does the work; this
module validates the settings and moves numpy arrays in and out. Units are the caller's, used
consistently (SI, or lattice units in the coupled solver).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rbcflow.errors import ConfigError
from rbcflow.solver.mesh import Mesh

SKALAK_FORMS = ("paper", "barthes-biesel", "neo-hookean")
VISCOSITY_FRAMES = ("reference", "current")

# SLS Maxwell spring k' = c kS; default from the convergence study in docs/membrane.md.
DEFAULT_K_PRIME_FACTOR = 300.0  # docs/membrane.md and docs/validation.md: the coupled study


def _nonneg(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise ConfigError(name, value, "must be a real number >= 0")
    if not math.isfinite(value) or value < 0:
        raise ConfigError(name, value, "must be finite and >= 0")
    return float(value)


@dataclass(frozen=True)
class MembraneParams:
    """Moduli and viscosities (MODEL.md sections 1 and 5).

    kS, kalpha: Skalak parameters (paper form: shear modulus kS/3, area modulus (kS + 2 kalpha)/3;
    Barthes-Biesel form: Gs = kS, C = kalpha/kS, shear modulus kS, area modulus kS + 2 kalpha).
    kB: bending modulus. mu_s, mu_d: membrane shear and dilatational viscosities.
    k_prime_factor c: SLS spring k' = c kS. viscosity_frame: the SLS law on the Green-strain
    rate in the reference frame ("reference") or on the current surface's rate of deformation
    ("current"), docs/membrane.md "The frame of the viscous law".
    """

    kS: float = 5.3e-6
    kalpha: float = 50 * 5.3e-6
    kB: float = 2e-19
    mu_s: float = 0.0
    mu_d: float = 0.0
    k_prime_factor: float = DEFAULT_K_PRIME_FACTOR
    skalak_form: str = "barthes-biesel"
    viscosity_frame: str = "current"

    def __post_init__(self) -> None:
        for name in ("kS", "kalpha", "kB", "mu_s", "mu_d", "k_prime_factor"):
            _nonneg(name, getattr(self, name))
        if self.skalak_form not in SKALAK_FORMS:
            raise ConfigError("skalak_form", self.skalak_form, f"must be one of {SKALAK_FORMS}")
        if self.viscosity_frame not in VISCOSITY_FRAMES:
            raise ConfigError(
                "viscosity_frame", self.viscosity_frame, f"must be one of {VISCOSITY_FRAMES}"
            )
        if (self.mu_s > 0 or self.mu_d > 0) and not (self.k_prime_factor > 0 and self.kS > 0):
            raise ConfigError(
                "k_prime_factor", self.k_prime_factor,
                "must be > 0 (with kS > 0) when a membrane viscosity is set",
            )  # fmt: skip

    @property
    def k_prime(self) -> float:
        return self.k_prime_factor * self.kS

    def shear_modulus(self) -> float:
        """Small-strain 2D shear modulus of the chosen elastic law (Gs = kS but for "paper")."""
        return self.kS / 3.0 if self.skalak_form == "paper" else self.kS

    def area_modulus(self) -> float:
        """Small-strain 2D area (dilation) modulus K: tension = K * (relative area change)."""
        if self.skalak_form == "neo-hookean":
            return 3.0 * self.kS  # area-incompressible neo-Hookean: K = 3 Gs (kalpha unused)
        s = 1.0 / 3.0 if self.skalak_form == "paper" else 1.0
        return s * (self.kS + 2.0 * self.kalpha)

    def to_core(self):  # -> rbcflow._core.membrane.Params
        from rbcflow import _core

        p = _core.membrane.Params()
        p.kS, p.kalpha, p.kB = self.kS, self.kalpha, self.kB
        p.mu_s, p.mu_d, p.k_prime = self.mu_s, self.mu_d, self.k_prime
        forms = {
            "paper": _core.membrane.SkalakForm.Paper,
            "barthes-biesel": _core.membrane.SkalakForm.BarthesBiesel,
            "neo-hookean": _core.membrane.SkalakForm.NeoHookean,
        }
        p.form = forms[self.skalak_form]
        frames = {
            "reference": _core.membrane.ViscosityFrame.Reference,
            "current": _core.membrane.ViscosityFrame.Current,
        }
        p.frame = frames[self.viscosity_frame]
        return p


def _positions(x: NDArray, nv: int) -> NDArray[np.float64]:
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.shape != (nv, 3):
        raise ConfigError("x", arr.shape, f"must be an ({nv}, 3) array of vertex positions")
    if not np.all(np.isfinite(arr)):
        raise ConfigError("x", "non-finite", "vertex positions must be finite")
    return arr


class MembraneModel:
    """Forces and energies of one membrane with a given stress-free reference mesh."""

    def __init__(self, mesh: Mesh, params: MembraneParams | None = None):
        from rbcflow import _core

        if not isinstance(mesh, Mesh):
            raise ConfigError("mesh", type(mesh).__name__, "must be an rbcflow.solver.mesh.Mesh")
        self.mesh = mesh
        self.params = params if params is not None else MembraneParams()
        self.core = _core.membrane.Membrane(
            mesh.points, mesh.triangles, mesh.edges, mesh.edge_opposite, self.params.to_core()
        )

    @property
    def nv(self) -> int:
        return self.mesh.nv

    def elastic_forces(self, x: NDArray) -> tuple[NDArray[np.float64], dict[str, float]]:
        """Skalak + bending forces (nv, 3) and the energies {'skalak', 'bending', 'total'}."""
        xx = _positions(x, self.nv)
        f = np.empty_like(xx)
        ws, wb = self.core.elastic_forces(xx, f)
        return f, {"skalak": ws, "bending": wb, "total": ws + wb}

    def energy(self, x: NDArray) -> float:
        return self.elastic_forces(x)[1]["total"]

    def viscous_forces_step(self, x: NDArray, dt: float, f: NDArray | None = None) -> NDArray:
        """SLS viscous forces added into f (a new zero array if None); advances the state by dt."""
        xx = _positions(x, self.nv)
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", dt, "must be a finite time step > 0")
        out = np.zeros_like(xx) if f is None else f
        if out.shape != xx.shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ConfigError("f", out.shape, "must be a C-contiguous float64 (nv, 3) array")
        self.core.viscous_forces_step(xx, float(dt), out)
        return out

    def viscous_state(self) -> NDArray[np.float64]:
        """(nt, 7): E_prev (xx, xy, yy), T_dev (xx, xy, yy), p, in each triangle's frame.

        With viscosity_frame = "current", T_dev is the shear branch's pulled-back Kirchhoff
        tension S_s = J F^-1 T F^-T and p the current isotropic tension
        (cpp/membrane/viscosity.hpp).
        """
        s = np.empty(self.core.viscous_state_size())
        self.core.get_viscous_state(s)
        return s.reshape(-1, 7)

    def set_viscous_state(self, state: NDArray) -> None:
        s = np.ascontiguousarray(state, dtype=np.float64).reshape(-1)
        if s.size != self.core.viscous_state_size() or not np.all(np.isfinite(s)):
            raise ConfigError(
                "viscous_state", s.shape, f"must hold {self.mesh.nt} x 7 finite values"
            )
        self.core.set_viscous_state(s)

    def strain_invariants(self, x: NDArray) -> NDArray[np.float64]:
        """(nt, 2): I1 = l1^2 + l2^2 - 2 and I2 = l1^2 l2^2 - 1 per triangle."""
        xx = _positions(x, self.nv)
        out = np.empty((self.mesh.nt, 2))
        self.core.strain_invariants(xx, out)
        return out

    def principal_stretches(self, x: NDArray) -> NDArray[np.float64]:
        """(nt, 2): l1 >= l2 from the invariants (l1^2 + l2^2 = I1 + 2, l1^2 l2^2 = I2 + 1)."""
        inv = self.strain_invariants(x)
        s, p = inv[:, 0] + 2.0, inv[:, 1] + 1.0
        disc = np.sqrt(np.maximum(s * s / 4.0 - p, 0.0))
        return np.sqrt(np.column_stack([s / 2.0 + disc, np.maximum(s / 2.0 - disc, 0.0)]))

    def dihedral_angles(self, x: NDArray) -> NDArray[np.float64]:
        xx = _positions(x, self.nv)
        out = np.empty(self.mesh.ne)
        self.core.dihedral_angles(xx, out)
        return out

    def theta0(self) -> NDArray[np.float64]:
        out = np.empty(self.mesh.ne)
        self.core.get_theta0(out)
        return out

    def set_theta0(self, theta0: NDArray) -> None:
        t = np.ascontiguousarray(theta0, dtype=np.float64)
        if t.shape != (self.mesh.ne,) or not np.all(np.isfinite(t)):
            raise ConfigError("theta0", t.shape, f"must be ({self.mesh.ne},) finite angles")
        self.core.set_theta0(t)


def external_forces(
    nv: int, vertices: NDArray, force: NDArray, per_vertex: bool = False
) -> NDArray[np.float64]:
    """Per-vertex external load: ``force`` (3,) on the given vertex indices.

    per_vertex=False splits the total force equally among the vertices (the stretching load's
    +F/N_e); per_vertex=True applies ``force`` to each of them.
    """
    idx = np.asarray(vertices, dtype=np.int64).reshape(-1)
    fv = np.asarray(force, dtype=np.float64)
    if idx.size == 0 or np.any(idx < 0) or np.any(idx >= nv) or np.unique(idx).size != idx.size:
        raise ConfigError("vertices", idx.tolist()[:8], f"must be distinct indices in [0, {nv})")
    if fv.shape != (3,) or not np.all(np.isfinite(fv)):
        raise ConfigError("force", fv.tolist(), "must be a finite 3-vector")
    out = np.zeros((nv, 3))
    out[idx] = fv if per_vertex else fv / idx.size
    return out


def extreme_vertices(points: NDArray, axis: int, fraction: float, largest: bool) -> NDArray:
    """Indices of the fraction of vertices with the largest (or smallest) coordinate on axis."""
    if not (0 < fraction <= 0.5):
        raise ConfigError("fraction", fraction, "must be in (0, 0.5]")
    n = max(1, int(round(fraction * len(points))))
    order = np.argsort(points[:, axis], kind="stable")
    return np.sort(order[-n:] if largest else order[:n])
