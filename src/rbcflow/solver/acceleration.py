"""The bounds on the time acceleration a at each moment of a run (docs/units.md).

Time acceleration scales the Stokes problem's stiffness and loads by a in lattice units
(rbcflow.solver.units) and leaves three things that grow with a and have bounds:

- inertia: the particle Reynolds number a rho r^2 / (mu_out t_min) <= 0.1 and the ratio of the
  box's viscous diffusion time to t_min, (L/2)^2 a rho / (mu_out t_min) <= 0.5, both with t_min
  the shortest time scale on which the cell and the flow change. Both are linear in t_min, so
  a may grow as the state slows down;
- the explicit coupling's stiffness: the stiffest membrane modulus over the lattice viscosity
  below the bound of the kernel (rbcflow.solver.checks), a fixed cap on a;
- the lattice Mach number of the load's fastest velocity, below 0.1, another fixed cap.

A fixed a takes t_min as the cell's response time t_cell (or the flow's 1/gdot where that is
shorter) for the whole run. An adaptive a (numerics.time_acceleration = "auto" or [lo, hi]) uses
that value only where nothing has been measured yet, right after a switch, and otherwise the
time scale measured from the run itself (rbcflow.driver.acceleration). `AccelerationLimits`
turns a time scale into the largest a all bounds allow, rounded down onto a grid of round
values (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten), so that the run changes a in
steps of at least 20 % and its time series reads clearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rbcflow.solver.units import (
    MAX_LATTICE_MACH,
    LatticeUnits,
    inertia_report,
    max_time_acceleration,
)

GRID = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)


def grid_floor(a: float) -> float:
    """The largest grid value <= a (a >= 1)."""
    if not a >= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(a) + 1e-12)
    best = decade
    for g in GRID:
        if g * decade <= a * (1 + 1e-12):
            best = g * decade
    return best


def grid_above(a: float) -> float:
    """The smallest grid value > a."""
    decade = 10.0 ** math.floor(math.log10(max(a, 1.0)) + 1e-12)
    for scale in (decade, 10 * decade):
        for g in GRID:
            if g * scale > a * (1 + 1e-12):
                return g * scale
    return 10 * decade  # unreachable


@dataclass(frozen=True)
class AccelerationLimits:
    """What bounds a, from the configuration and the rest state (all at a = 1)."""

    lo: float  # the configured range
    hi: float
    units1: LatticeUnits  # the lattice at a = 1
    radius_m: float
    mu_out: float
    box_min_m: float
    stiffness1: float  # the stiffest modulus over the lattice viscosity at a = 1
    stiffness_bound: float
    mach1: float  # lattice Mach number of the load's fastest velocity at a = 1
    t_cell_s: float  # the cell's response time (rbcflow.solver.checks.response_time)
    t_fast_s: float  # its fluid-only part mu_out r / G: the first response to a switch
    t_flow_s: float  # the flow's own time 1/gdot (inf for stretching)

    @property
    def a_stiffness(self) -> float:
        return self.stiffness_bound / self.stiffness1 if self.stiffness1 > 0 else math.inf

    @property
    def a_mach(self) -> float:
        return MAX_LATTICE_MACH / self.mach1 if self.mach1 > 0 else math.inf

    def a_inertia(self, t_min_s: float) -> float:
        """The largest a the two inertia bounds allow for changes on the time scale t_min."""
        if not t_min_s > 0:
            return 1.0
        if math.isinf(t_min_s):
            return math.inf
        report = inertia_report(self.units1, self.radius_m, self.mu_out, self.box_min_m, t_min_s)
        return max_time_acceleration(report)

    def allowed(self, t_min_s: float) -> float:
        """The largest a every bound allows at time scale t_min (not rounded, not clamped)."""
        return min(self.a_stiffness, self.a_mach, self.a_inertia(t_min_s))

    def choose(self, t_min_s: float) -> float:
        """The a to run at: the allowed value rounded down onto the grid, inside [lo, hi]."""
        a = self.allowed(t_min_s)
        if a >= self.hi:
            return self.hi
        return max(self.lo, grid_floor(a))

    def static_time_scale(self, load_on: bool) -> float:
        """The time scale a fixed a is checked with: t_cell, or 1/gdot where shorter and the
        flow is on."""
        return min(self.t_cell_s, self.t_flow_s) if load_on else self.t_cell_s

    def switch_time_scale(self, load_on: bool) -> float:
        """The time scale an adaptive a assumes right after a switch, before it has measured
        one: the fluid-only response mu_out r / G (or 1/gdot where shorter and the flow is on).
        A membrane with viscosity answers a sudden load first with its instantaneous springs
        on this time (the SLS branch k' in series with mu_m), and only then slowly on t_cell."""
        return min(self.t_fast_s, self.t_flow_s) if load_on else self.t_fast_s

    @property
    def start(self) -> float:
        """The a of t = 0, chosen with the switch time scale of the loading."""
        return self.choose(self.switch_time_scale(True))

    def describe(self) -> str:
        return (
            f"adaptive time acceleration in [{self.lo:g}, {self.hi:g}]: stiffness allows "
            f"{self.a_stiffness:.3g}, Mach {self.a_mach:.3g}, inertia "
            f"{self.a_inertia(self.t_cell_s):.3g} at t_cell = {self.t_cell_s:.3g} s"
        )
