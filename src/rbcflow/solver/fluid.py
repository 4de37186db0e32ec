"""The D3Q19 lattice-Boltzmann fluid (lattice units), a checked front end of the C++ core.

``Fluid`` validates every setting before the C++ object is built, exposes the force and phase
fields as writeable numpy views of the C++ storage (no copies), and turns an unstable run (NaN or
lattice Mach number above 0.3) into :class:`rbcflow.errors.InstabilityError` at the step where it
appeared. The coupled solver uses ``Fluid.core`` (``rbcflow._core.lattice.Lattice64/32``) directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rbcflow import _core
from rbcflow.errors import ConfigError, InstabilityError

CS = 1.0 / math.sqrt(3.0)  # lattice speed of sound
MACH_SETTING_LIMIT = 0.1  # settings must keep |u|/c_s below this
MACH_STOP = float(_core.lattice.MACH_LIMIT)  # run stops above this
COLLISIONS = {"bgk": _core.lattice.Collision.BGK, "trt": _core.lattice.Collision.TRT}
PRECISIONS = {"fp64": _core.lattice.Lattice64, "fp32": _core.lattice.Lattice32}
Q = 19
C = np.array(
    [
        [0, 0, 0],
        [1, 0, 0],
        [-1, 0, 0],
        [0, 1, 0],
        [0, -1, 0],
        [0, 0, 1],
        [0, 0, -1],
        [1, 1, 0],
        [-1, -1, 0],
        [1, -1, 0],
        [-1, 1, 0],
        [1, 0, 1],
        [-1, 0, -1],
        [1, 0, -1],
        [-1, 0, 1],
        [0, 1, 1],
        [0, -1, -1],
        [0, 1, -1],
        [0, -1, 1],
    ],
    dtype=np.int64,
)
W = np.array([1 / 3] + [1 / 18] * 6 + [1 / 36] * 12)


def viscosity_from_tau(tau: float) -> float:
    """Kinematic viscosity nu = c_s^2 (tau - 1/2) in lattice units."""
    return (tau - 0.5) / 3.0


def tau_from_viscosity(nu: float) -> float:
    return 3.0 * nu + 0.5


def _check_tau(setting: str, tau: Any) -> float:
    ok = isinstance(tau, (int, float, np.floating)) and not isinstance(tau, bool)
    if not ok or not math.isfinite(float(tau)) or float(tau) <= 0.5:
        raise ConfigError(setting, tau, "relaxation time must be a finite number > 1/2")
    return float(tau)


def _check_vector(setting: str, v: Any) -> tuple[float, float, float]:
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(setting, v, "a vector of three finite numbers") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(setting, v, "a vector of three finite numbers")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _check_shape(shape: Any) -> tuple[int, int, int]:
    allowed = "three integers >= 1 (nx, ny, nz)"
    if not isinstance(shape, Sequence) or isinstance(shape, str) or len(shape) != 3:
        raise ConfigError("shape", shape, allowed)
    out = []
    for s in shape:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or int(s) < 1:
            raise ConfigError("shape", shape, allowed)
        out.append(int(s))
    if out[0] * out[1] * out[2] > 2**31:
        raise ConfigError("shape", shape, "at most 2^31 nodes")
    return (out[0], out[1], out[2])


class Fluid:
    """D3Q19 lattice-Boltzmann fluid in lattice units (dx = dt = 1, c_s^2 = 1/3).

    Parameters
    ----------
    shape: (nx, ny, nz) nodes.
    tau: relaxation time of phase 0 (all phases start with it; see ``set_tau``).
    collision: "bgk" or "trt".
    precision: "fp64" or "fp32" storage (populations stored as f - w_q).
    magic: TRT magic parameter Lambda = (tau+ - 1/2)(tau- - 1/2), > 0 (3/16 puts half-way
        bounce-back walls exactly mid-link for Poiseuille flow).
    walls: None (periodic in z) or {"lower": (ux, uy, uz), "upper": (ux, uy, uz)}: half-way
        bounce-back planes at z = -1/2 and z = nz - 1/2 moving tangentially with these velocities.
    body_force: optional uniform force density (fx, fy, fz) written into the force field; with
        walls, the Poiseuille peak F nz^2 / (8 nu) must stay below Mach 0.1.
    rho0, u0: initial uniform equilibrium.
    """

    def __init__(
        self,
        shape: Sequence[int],
        tau: float,
        collision: str = "bgk",
        precision: str = "fp64",
        magic: float = 3.0 / 16.0,
        walls: Mapping[str, Sequence[float]] | None = None,
        body_force: Sequence[float] | None = None,
        rho0: float = 1.0,
        u0: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.shape = _check_shape(shape)
        tau = _check_tau("tau", tau)
        if collision not in COLLISIONS:
            raise ConfigError("collision", collision, f"one of {sorted(COLLISIONS)}")
        if precision not in PRECISIONS:
            raise ConfigError("precision", precision, f"one of {sorted(PRECISIONS)}")
        if (
            isinstance(magic, bool)
            or not isinstance(magic, (int, float, np.floating))
            or not math.isfinite(float(magic))
            or float(magic) <= 0.0
        ):
            raise ConfigError("magic", magic, "TRT magic parameter must be a finite number > 0")
        u_lo = u_hi = (0.0, 0.0, 0.0)
        if walls is not None:
            if not isinstance(walls, Mapping) or set(walls) - {"lower", "upper"}:
                raise ConfigError("walls", walls, "None or a dict with keys 'lower' and 'upper'")
            u_lo = _check_vector("walls.lower", walls.get("lower", (0.0, 0.0, 0.0)))
            u_hi = _check_vector("walls.upper", walls.get("upper", (0.0, 0.0, 0.0)))
            for name, u in (("walls.lower", u_lo), ("walls.upper", u_hi)):
                if u[2] != 0.0:
                    raise ConfigError(name, u, "a wall moves tangentially only (u_z = 0)")
                mach = math.hypot(*u) / CS
                if mach > MACH_SETTING_LIMIT:
                    raise ConfigError(
                        name, u, f"lattice Mach number |u|/c_s = {mach:.3g} must be <= 0.1"
                    )
        if (
            isinstance(rho0, bool)
            or not isinstance(rho0, (int, float))
            or not (0.5 <= float(rho0) <= 2.0)
        ):
            raise ConfigError("rho0", rho0, "initial density in [0.5, 2] (lattice units)")
        u0v = _check_vector("u0", u0)
        if math.hypot(*u0v) / CS > MACH_SETTING_LIMIT:
            raise ConfigError("u0", u0, "lattice Mach number |u|/c_s must be <= 0.1")
        force = None
        if body_force is not None:
            force = _check_vector("body_force", body_force)
            if any(force):
                if walls is None:
                    raise ConfigError(
                        "body_force",
                        body_force,
                        "zero in a fully periodic box (a uniform force accelerates it without "
                        "bound); set walls",
                    )
                nu = viscosity_from_tau(tau)
                peak = math.hypot(force[0], force[1]) * self.shape[2] ** 2 / (8.0 * nu)
                if peak / CS > MACH_SETTING_LIMIT:
                    raise ConfigError(
                        "body_force",
                        body_force,
                        f"Poiseuille peak velocity F nz^2/(8 nu) = {peak:.3g} gives Mach "
                        f"{peak / CS:.3g}; must be <= 0.1",
                    )
        self.collision = collision
        self.precision = precision
        self.magic = float(magic)
        self.walls = None if walls is None else {"lower": u_lo, "upper": u_hi}
        self.core = PRECISIONS[precision](*self.shape, COLLISIONS[collision], float(magic))
        self.core.set_tau(0, tau)
        self.core.set_tau(1, tau)
        for p in range(2, 256):
            self.core.set_tau(p, tau)
        self.core.set_walls_z(walls is not None, u_lo, u_hi)
        self.force: np.ndarray = self.core.force()
        self.phase: np.ndarray = self.core.phase()
        if force is not None:
            self.force[...] = force
        self.core.init_equilibrium(float(rho0), u0v)

    @property
    def n(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def time_step(self) -> int:
        return int(self.core.time_step)

    def set_tau(self, phase: int, tau: float) -> None:
        if isinstance(phase, bool) or not isinstance(phase, (int, np.integer)):
            raise ConfigError("phase", phase, "an integer in [0, 255]")
        if not 0 <= int(phase) <= 255:
            raise ConfigError("phase", phase, "an integer in [0, 255]")
        self.core.set_tau(int(phase), _check_tau(f"tau[{phase}]", tau))

    def tau(self, phase: int = 0) -> float:
        return float(self.core.tau(int(phase)))

    def init_equilibrium(self, rho: Any, u: Any) -> None:
        """Equilibrium populations at density rho and velocity u (scalars/vector or fields)."""
        rho_f = np.ascontiguousarray(np.broadcast_to(np.asarray(rho, float), self.shape))
        u_f = np.ascontiguousarray(np.broadcast_to(np.asarray(u, float), (*self.shape, 3)))
        if not (np.all(np.isfinite(rho_f)) and np.all(np.isfinite(u_f))):
            raise ConfigError("initial state", "non-finite", "finite density and velocity")
        if np.any(rho_f <= 0):
            raise ConfigError("initial density", float(rho_f.min()), "> 0")
        mach = float(np.sqrt((u_f**2).sum(axis=-1)).max()) / CS
        if mach > MACH_SETTING_LIMIT:
            raise ConfigError("initial velocity", f"Mach {mach:.3g}", "lattice Mach <= 0.1")
        self.core.init_equilibrium_fields(rho_f, u_f)

    def macroscopic(self) -> tuple[np.ndarray, np.ndarray]:
        """Density (nx, ny, nz) and force-corrected velocity (nx, ny, nz, 3), float64."""
        rho = np.empty(self.shape)
        u = np.empty((*self.shape, 3))
        self.core.macroscopic(rho, u)
        return rho, u

    def density(self) -> np.ndarray:
        return self.macroscopic()[0]

    def velocity(self) -> np.ndarray:
        return self.macroscopic()[1]

    def step(self, n: int = 1) -> Any:
        """Run n collide-and-stream steps in C++; InstabilityError at the step it went unstable."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or int(n) < 0:
            raise ConfigError("steps", n, "an integer >= 0")
        status = self.core.run(int(n))
        if status.code == 1:
            raise InstabilityError("NaN in the lattice-Boltzmann populations", self.time_step)
        if status.code == 2:
            raise InstabilityError(
                f"lattice Mach number {status.max_mach:.3g} exceeds {MACH_STOP}", self.time_step
            )
        return status

    def add_velocity(self, du: np.ndarray) -> None:
        """Superpose the velocity field du (nx, ny, nz, 3), lattice units, on the fluid: every
        node's populations move by f_eq(rho, u + du) - f_eq(rho, u), with u the force-corrected
        velocity the collision uses. Density and the non-equilibrium part stay as they are, the
        momentum grows by rho du. Used to switch a load's far-field flow on or off at once, as
        the Stokes limit does (rbcflow.solver.simulation)."""
        du = np.asarray(du, dtype=float)
        if du.shape != (*self.shape, 3):
            raise ConfigError("du", f"shape {du.shape}", f"the lattice shape {(*self.shape, 3)}")
        if not np.all(np.isfinite(du)):
            raise ConfigError("du", "non-finite", "a finite velocity field")
        f = self.populations()
        rho, u = self.macroscopic()
        v = u + du
        mach = float(np.sqrt((v**2).sum(axis=-1)).max()) / CS
        if mach > MACH_SETTING_LIMIT:
            raise ConfigError("added velocity", f"Mach {mach:.3g}", "lattice Mach <= 0.1")
        cu = np.einsum("qa,xyza->qxyz", C.astype(float), u)
        cv = np.einsum("qa,xyza->qxyz", C.astype(float), v)
        u2 = (u**2).sum(axis=-1)
        v2 = (v**2).sum(axis=-1)
        f += (W[:, None, None, None] * rho) * (
            3.0 * (cv - cu) + 4.5 * (cv**2 - cu**2) - 1.5 * (v2 - u2)
        )
        self.core.set_populations(np.ascontiguousarray(f))

    def rescale_time_unit(self, r: float) -> None:
        """Put the fluid's state into a time unit r times the old one (a time acceleration
        changed by r; rbcflow.solver.acceleration). The SI state stays what it was: velocities,
        the density's departure from 1 (pressure, M L^-1 T^-2) and the non-equilibrium part
        (the viscous stress, at a viscosity that keeps its lattice value) all grow by r. Each
        node's populations f = f_eq(rho, u) + f_neq, u the force-corrected velocity, become
        f_eq(1 + r (rho - 1), r u) + r f_neq, and the force field grows by r (it is the next
        step's to recompute, at the new moduli)."""
        if not (r > 0 and math.isfinite(r)):
            raise ConfigError("time-unit ratio", r, "a positive finite number")
        f = self.populations()
        rho, u = self.macroscopic()
        feq = _equilibrium(rho, u)
        f -= feq
        f *= r
        f += _equilibrium(1.0 + r * (rho - 1.0), r * u)
        self.core.set_populations(np.ascontiguousarray(f))
        self.force *= r

    def populations(self) -> np.ndarray:
        """Canonical populations f_q(x), shape (19, nx, ny, nz), float64, whatever the parity."""
        f = np.empty((Q, *self.shape))
        self.core.get_populations(f)
        return f

    def state(self) -> dict[str, Any]:
        """Everything a checkpoint needs to continue bit-identically (fp64 storage)."""
        return {
            "populations": self.populations(),
            "force": np.array(self.force, dtype=float),
            "phase": np.array(self.phase),
            "tau": np.array([self.tau(p) for p in range(256)]),
            "time_step": self.time_step,
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        f = np.ascontiguousarray(state["populations"], dtype=float)
        if f.shape != (Q, *self.shape) or not np.all(np.isfinite(f)):
            raise ConfigError("populations", f.shape, f"finite array of shape {(Q, *self.shape)}")
        self.core.set_populations(f)
        self.force[...] = state["force"]
        self.phase[...] = state["phase"]
        for p, t in enumerate(np.asarray(state["tau"], dtype=float)):
            self.core.set_tau(p, float(t))
        self.core.set_time_step(int(state["time_step"]))


def _equilibrium(rho: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The D3Q19 second-order equilibrium, shape (19, nx, ny, nz), of fields rho and u."""
    cu = np.einsum("qa,xyza->qxyz", C.astype(float), u)
    u2 = (u**2).sum(axis=-1)
    return (W[:, None, None, None] * rho) * (1.0 + 3.0 * cu + 4.5 * cu**2 - 1.5 * u2)
