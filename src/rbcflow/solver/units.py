"""Physical (SI) <-> lattice units.

The lattice is fixed by two choices (MODEL.md section 4): the cell radius in lattice spacings,
R = r / dx, and the outer relaxation time tau_out, which sets the lattice kinematic viscosity
nu_lat = (tau_out - 1/2) / 3 and therefore the time step dt = nu_lat dx^2 / nu_phys.

Time acceleration a >= 1 (option ``time_acceleration``). Every conversion below uses a time unit
``a dt`` and a mass unit ``a rho dx^3``. Then fluid viscosities and membrane viscosities keep their
lattice values, while elastic moduli, bending modulus, forces and rates are a times larger in
lattice units: all dimensionless groups of the Stokes problem (Ca, F/(kS r), Bq, kB/(kS r^2),
kalpha/kS, lambda) are unchanged and each lattice step covers a times more physical time. The only
group that changes is inertia: the Reynolds number grows by a (the fluid behaves as if it were a
times denser). `inertia_report` quantifies that and `check_inertia` refuses settings past the
documented bounds.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from rbcflow.errors import ConfigError

if TYPE_CHECKING:
    from rbcflow.config import RunConfig

CS2 = 1.0 / 3.0  # lattice speed of sound squared

# Bounds (documented in docs/units.md).
MAX_LATTICE_MACH = 0.1
MAX_PARTICLE_REYNOLDS = 0.1
MAX_DIFFUSION_RATIO = 0.5


@dataclass(frozen=True)
class LatticeUnits:
    """Conversion between SI and lattice units.

    Attributes are SI: ``dx`` [m], ``dt`` [s] (the plain LBM time step, before acceleration),
    ``rho`` [kg/m^3], ``time_acceleration`` (dimensionless >= 1).
    """

    dx: float
    dt: float
    rho: float
    time_acceleration: float = 1.0

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def from_cell(
        cls,
        radius_m: float,
        radius_lattice: float,
        mu_out: float,
        rho: float,
        tau_out: float = 1.0,
        time_acceleration: float = 1.0,
    ) -> LatticeUnits:
        if not (radius_m > 0 and math.isfinite(radius_m)):
            raise ConfigError("cell.radius", radius_m, "must be a positive length")
        if not radius_lattice > 0:
            raise ConfigError("numerics.radius_lattice", radius_lattice, "must be > 0")
        if not tau_out > 0.5:
            raise ConfigError("numerics.tau", tau_out, "must be > 1/2 (positive viscosity)")
        if not (mu_out > 0 and rho > 0):
            raise ConfigError("fluid.mu_out", mu_out, "viscosity and density must be > 0")
        if not time_acceleration >= 1.0:
            raise ConfigError("numerics.time_acceleration", time_acceleration, "must be >= 1")
        dx = radius_m / radius_lattice
        nu_lat = CS2 * (tau_out - 0.5)
        dt = nu_lat * dx * dx / (mu_out / rho)
        return cls(dx=dx, dt=dt, rho=rho, time_acceleration=time_acceleration)

    @classmethod
    def from_config(cls, cfg: RunConfig, time_acceleration: float | None = None) -> LatticeUnits:
        """The units of a run: R, tau_out and a from ``numerics``, r, mu_out, rho from the cell
        and the fluid. An adaptive a (rbcflow.solver.acceleration) gives the units at a = 1
        unless ``time_acceleration`` is given."""
        c, n, f = cfg.cell, cfg.numerics, cfg.fluid
        if time_acceleration is None:
            fixed = n.time_acceleration
            time_acceleration = 1.0 if n.adaptive_acceleration else float(fixed)  # type: ignore[arg-type]
        return cls.from_cell(c.radius, n.radius_lattice, f.mu_out, f.rho, n.tau, time_acceleration)

    def with_acceleration(self, time_acceleration: float) -> LatticeUnits:
        """The same lattice at another time acceleration."""
        if not time_acceleration >= 1.0:
            raise ConfigError("numerics.time_acceleration", time_acceleration, "must be >= 1")
        return LatticeUnits(self.dx, self.dt, self.rho, float(time_acceleration))

    # ---- base units ---------------------------------------------------------------------
    @property
    def time_unit(self) -> float:
        """Physical seconds covered by one lattice step (a dt)."""
        return self.time_acceleration * self.dt

    @property
    def mass_unit(self) -> float:
        """Physical kilograms of one lattice mass unit (a rho dx^3)."""
        return self.time_acceleration * self.rho * self.dx**3

    def _unit(self, mass: int, length: int, time: int) -> float:
        return self.mass_unit**mass * self.dx**length * self.time_unit**time

    def to_lattice(self, value_si: float, mass: int, length: int, time: int) -> float:
        """Convert a value of dimension M^mass L^length T^time from SI to lattice units."""
        return value_si / self._unit(mass, length, time)

    def to_si(self, value_lattice: float, mass: int, length: int, time: int) -> float:
        return value_lattice * self._unit(mass, length, time)

    # ---- named conversions (SI -> lattice) ------------------------------------------------
    def length(self, metres: float) -> float:
        return metres / self.dx

    def time(self, seconds: float) -> float:
        return seconds / self.time_unit

    def steps(self, seconds: float) -> int:
        """Number of whole lattice steps covering at least ``seconds``."""
        return max(1, math.ceil(seconds / self.time_unit - 1e-9))

    def rate(self, per_second: float) -> float:
        return per_second * self.time_unit

    def velocity(self, metres_per_second: float) -> float:
        return self.to_lattice(metres_per_second, 0, 1, -1)

    def force(self, newton: float) -> float:
        return self.to_lattice(newton, 1, 1, -2)

    def force_density(self, newton_per_m3: float) -> float:
        return self.to_lattice(newton_per_m3, 1, -2, -2)

    def dynamic_viscosity(self, pascal_second: float) -> float:
        return self.to_lattice(pascal_second, 1, -1, -1)

    def surface_modulus(self, newton_per_metre: float) -> float:
        return self.to_lattice(newton_per_metre, 1, 0, -2)

    def bending_modulus(self, newton_metre: float) -> float:
        return self.to_lattice(newton_metre, 1, 2, -2)

    def membrane_viscosity(self, newton_second_per_metre: float) -> float:
        return self.to_lattice(newton_second_per_metre, 1, 0, -1)

    def tau(self, pascal_second: float) -> float:
        """LBM relaxation time giving dynamic viscosity mu (density 1 in lattice units)."""
        return self.dynamic_viscosity(pascal_second) / CS2 + 0.5

    # ---- named conversions (lattice -> SI) ------------------------------------------------
    def seconds(self, steps: float) -> float:
        return steps * self.time_unit

    def metres(self, lattice_length: float) -> float:
        return lattice_length * self.dx

    def metres_per_second(self, lattice_velocity: float) -> float:
        return self.to_si(lattice_velocity, 0, 1, -1)

    def newton(self, lattice_force: float) -> float:
        return self.to_si(lattice_force, 1, 1, -2)

    def to_dict(self) -> dict[str, float]:
        d = asdict(self)
        d["time_unit"] = self.time_unit
        return d


@dataclass(frozen=True)
class InertiaReport:
    """How far a run is from the Stokes limit the model assumes (docs/units.md)."""

    reynolds_particle: float  # rho_eff * r^2 / (mu_out * t_min)
    diffusion_ratio: float  # (box half-width)^2 / nu_eff  over  t_min
    t_min_s: float  # shortest expected physical time scale
    time_acceleration: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def inertia_report(
    units: LatticeUnits, radius_m: float, mu_out: float, box_min_m: float, t_min_s: float
) -> InertiaReport:
    """Reynolds number and viscous-diffusion ratio with the accelerated (effective) density.

    With time acceleration a the fluid responds as if its density were a rho: the particle
    Reynolds number Re_p = a rho r^2 / (mu t_min) (velocity scale r / t_min), and the time for
    momentum to diffuse across half the smallest box width, (L/2)^2 a rho / mu, compared to t_min.
    Both must be small for the quasi-steady Stokes flow behind the paper's results.
    """
    rho_eff = units.time_acceleration * units.rho
    re_p = rho_eff * radius_m**2 / (mu_out * t_min_s)
    diff = (0.5 * box_min_m) ** 2 * rho_eff / mu_out / t_min_s
    return InertiaReport(re_p, diff, t_min_s, units.time_acceleration)


def max_time_acceleration(report: InertiaReport) -> float:
    """The largest a both inertia measures allow (each grows linearly with a)."""
    a = report.time_acceleration
    return min(
        a * MAX_PARTICLE_REYNOLDS / report.reynolds_particle,
        a * MAX_DIFFUSION_RATIO / report.diffusion_ratio,
    )


def check_inertia(report: InertiaReport) -> None:
    a_max = math.floor(max_time_acceleration(report))
    hint = (
        f"lower it to at most {a_max:g}"
        if a_max >= 1
        else "even a = 1 is past the bound: the load is outside the Stokes regime of the model"
    )
    if report.reynolds_particle > MAX_PARTICLE_REYNOLDS:
        raise ConfigError(
            "numerics.time_acceleration",
            report.time_acceleration,
            f"gives particle Reynolds number {report.reynolds_particle:.3g} > "
            f"{MAX_PARTICLE_REYNOLDS} (shortest time scale {report.t_min_s:.3g} s); {hint}",
        )
    if report.diffusion_ratio > MAX_DIFFUSION_RATIO:
        raise ConfigError(
            "numerics.time_acceleration",
            report.time_acceleration,
            f"gives viscous diffusion time across the box {report.diffusion_ratio:.3g} x the "
            f"shortest time scale {report.t_min_s:.3g} s (> {MAX_DIFFUSION_RATIO}); {hint}",
        )


def check_mach(lattice_velocity: float, setting: str, value: object) -> None:
    """Refuse a setting whose expected lattice velocity passes Mach 0.1."""
    mach = abs(lattice_velocity) / math.sqrt(CS2)
    if not mach <= MAX_LATTICE_MACH:
        raise ConfigError(
            setting,
            value,
            f"drives lattice Mach number {mach:.3g} > {MAX_LATTICE_MACH}; reduce it or "
            "refine the lattice / lower time_acceleration",
        )
