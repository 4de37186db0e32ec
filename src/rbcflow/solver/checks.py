"""The settings a configuration implies once the lattice is known, checked before any allocation.

`derive` computes the units, the box, the load, the placed rest mesh and the lattice description
of a run and refuses (ConfigError, naming the setting and the bound) what cannot work: a cell that
does not fit in its box with room for the IBM kernel, mesh edges far from dx, a lattice Mach
number past 0.1, inertia past the bounds of docs/units.md under time acceleration, a membrane too
stiff for the explicit coupling, tau_in too large. It allocates no lattice and no membrane, so a
sweep checks every point with it in a fraction of a second; `Simulation` builds on its result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rbcflow.config import RunConfig
from rbcflow.errors import ConfigError
from rbcflow.solver.acceleration import AccelerationLimits
from rbcflow.solver.loads import Box, Load, make_load
from rbcflow.solver.membrane import MembraneParams
from rbcflow.solver.mesh import Mesh
from rbcflow.solver.shapes import rbc_mesh
from rbcflow.solver.units import (
    InertiaReport,
    LatticeUnits,
    check_inertia,
    check_mach,
    inertia_report,
)

KERNEL_WIDTH = {"peskin2": 2, "peskin3": 3, "peskin4": 4}
# Mean mesh edge length allowed, in lattice spacings (IBM needs edges ~ dx: much longer edges let
# fluid leak through the membrane, much shorter ones waste vertices and stiffen the time step).
EDGE_RANGE = (0.4, 2.0)
# Explicit IBM coupling: the stiffest membrane modulus (kalpha, or the SLS spring k' when there is
# membrane viscosity) over the lattice viscosity must stay below a bound that grows with the kernel
# width (a wider kernel filters the mesh-scale modes that go unstable first). Measured with the
# stretching example (R = 8, n = 8, mu_m = 1.59e-7 N s/m, 15 000 steps of loading, k' varied;
# docs/validation.md): peskin2 stable at 6, unstable at 7 and 8; peskin3 stable at 12, unstable at
# 16; peskin4 stable at 24, unstable at 48 (and D wrong at 32). The bounds keep a factor 2 below the
# largest stable value.
MAX_MEMBRANE_STIFFNESS = {"peskin2": 3.0, "peskin3": 6.0, "peskin4": 12.0}


@dataclass(frozen=True)
class Lattice:
    """What the lattice of a run looks like (reported in every summary)."""

    shape: tuple[int, int, int]
    dx_m: float
    dt_s: float
    tau_out: float
    tau_in: float
    steps_per_elastic_time: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "shape": list(self.shape),
            "dx_m": self.dx_m,
            "dt_s": self.dt_s,
            "tau_out": self.tau_out,
            "tau_in": self.tau_in,
            "steps_per_elastic_time": self.steps_per_elastic_time,
        }


def shear_modulus(cfg: RunConfig) -> float:
    """G (N/m), the small-strain shear modulus of the chosen elastic law (kS for Barthes-Biesel,
    kS/3 for the paper's printed form; docs/membrane.md)."""
    cell = cfg.cell
    return MembraneParams(
        kS=cell.kS, kalpha=cell.kalpha, skalak_form=cell.skalak_form
    ).shear_modulus()


def response_time(cfg: RunConfig) -> float:
    """The cell's viscoelastic response time t_cell = (mu_out r + mu_m) / G (s): the fluid's
    and the membrane's dissipation against the cell's elasticity (G: `shear_modulus`)."""
    return (cfg.fluid.mu_out * cfg.cell.radius + cfg.cell.mu_m) / shear_modulus(cfg)


@dataclass(frozen=True)
class Derived:
    """What a configuration gives on its lattice, before anything is allocated."""

    units: LatticeUnits
    box: Box
    load: Load
    mesh: Mesh  # the rest shape, centred at the origin, in m
    triangles: np.ndarray  # (nt, 3) int32
    x_rest_m: np.ndarray  # (nv, 3) the rest shape oriented for the load, m
    x0: np.ndarray  # (nv, 3) the rest shape placed in the box, lattice units
    lattice: Lattice
    inertia: InertiaReport
    stiffness: float  # the stiffest membrane modulus over the lattice viscosity
    sigma_Pa: float  # the load's characteristic stress (MODEL.md section 7)
    acceleration: AccelerationLimits  # what bounds a (an adaptive a's start is units' a)

    @property
    def has_walls(self) -> bool:
        return self.load.wall_velocities(self.box) is not None


def derive(cfg: RunConfig) -> Derived:
    """Check every setting that needs the lattice and return what they give (ConfigError if not)."""
    num, cell, fluid = cfg.numerics, cfg.cell, cfg.fluid
    u = LatticeUnits.from_config(cfg)  # at a = 1 where a is adaptive
    load = make_load(cfg.setup, cfg.load.strength, fluid.mu_out, cfg.load.fraction)
    box = Box.from_size(cfg.box.size, u.dx)
    mesh = rbc_mesh(num.mesh_frequency, cell.radius, (cell.C0, cell.C1, cell.C2))
    triangles = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
    x_rest_m = load.orient(np.asarray(mesh.points, dtype=np.float64))
    limits = acceleration_limits(cfg, u, box, load, x_rest_m, triangles)
    if num.adaptive_acceleration:
        u = u.with_acceleration(limits.start)  # checked below as a fixed a would be
    x0 = x_rest_m / u.dx + box.centre_lattice
    _check_geometry(cfg, u, box, load, mesh, x0)
    lattice = Lattice(
        box.shape, u.dx, u.time_unit, num.tau, u.tau(fluid.mu_in), u.time(cfg.elastic_time)
    )
    inertia, stiffness = _check_flow(cfg, u, box, load, x_rest_m, triangles)
    return Derived(
        units=u,
        box=box,
        load=load,
        mesh=mesh,
        triangles=triangles,
        x_rest_m=x_rest_m,
        x0=x0,
        lattice=lattice,
        inertia=inertia,
        stiffness=stiffness,
        sigma_Pa=float(load.sigma(x_rest_m, triangles)),
        acceleration=limits,
    )


def stiffest_modulus(cfg: RunConfig) -> tuple[str, float]:
    """The explicit coupling's stiffest small-strain modulus (N/m) and the setting behind it:
    the law's area modulus K (the shear modulus is always the smaller), or the SLS spring k'
    when mu_m > 0 (the Maxwell branch answers a fast strain with k' on top of the elastic law)."""
    cell = cfg.cell
    law = MembraneParams(kS=cell.kS, kalpha=cell.kalpha, skalak_form=cell.skalak_form)
    stiff = {"cell.kalpha": law.area_modulus()}
    if cell.mu_m > 0:
        stiff["cell.kprime_ratio"] = cell.kprime
    return max(stiff.items(), key=lambda kv: kv[1])


def acceleration_limits(
    cfg: RunConfig, u: LatticeUnits, box: Box, load: Load, x_rest_m: np.ndarray, tri: np.ndarray
) -> AccelerationLimits:
    """The bounds on a (rbcflow.solver.acceleration), from the units ``u`` at any a."""
    u1 = u.with_acceleration(1.0)
    lo, hi = cfg.numerics.acceleration_range
    rate = load.rate_scale()
    _, modulus = stiffest_modulus(cfg)
    v = load.max_velocity(box, x_rest_m, tri)
    return AccelerationLimits(
        lo=lo,
        hi=hi,
        units1=u1,
        radius_m=cfg.cell.radius,
        mu_out=cfg.fluid.mu_out,
        box_min_m=min(box.size_m),
        stiffness1=u1.surface_modulus(modulus) / u1.dynamic_viscosity(cfg.fluid.mu_out),
        stiffness_bound=MAX_MEMBRANE_STIFFNESS[cfg.numerics.ibm_kernel],
        mach1=abs(u1.velocity(v)) / math.sqrt(1.0 / 3.0),
        t_cell_s=response_time(cfg),
        t_fast_s=cfg.fluid.mu_out * cfg.cell.radius / shear_modulus(cfg),
        t_flow_s=1.0 / rate if rate > 0 else math.inf,
    )


def _check_geometry(
    cfg: RunConfig, u: LatticeUnits, box: Box, load: Load, mesh: Mesh, x0: np.ndarray
) -> None:
    kernel = KERNEL_WIDTH[cfg.numerics.ibm_kernel]
    lo, hi = x0.min(axis=0), x0.max(axis=0)
    margin = 0.5 * kernel + 1.0
    names = "xyz"
    walls = load.wall_velocities(box) is not None
    for axis in range(3):
        n = box.shape[axis]
        if walls and axis == 2:
            ok = lo[axis] >= -0.5 + margin and hi[axis] <= n - 0.5 - margin
            what = "the wall gap"
        else:
            # the supports of the cell and of its periodic image must not touch
            ok = (hi[axis] - lo[axis]) <= n - kernel - 1
            what = "the periodic box"
        if not ok:
            raise ConfigError(
                "box.size",
                [s for s in cfg.box.size],
                f"the cell ({(hi[axis] - lo[axis]) * u.dx * 1e6:.3g} um along "
                f"{names[axis]}) does not fit in {what} with room for the {kernel}-point "
                "kernel; enlarge the box or refine the lattice",
            )
    edges = np.asarray(mesh.edges)
    lengths = np.linalg.norm(x0[edges[:, 0]] - x0[edges[:, 1]], axis=1)
    mean = float(lengths.mean())
    if not EDGE_RANGE[0] <= mean <= EDGE_RANGE[1]:
        raise ConfigError(
            "numerics.mesh_frequency",
            cfg.numerics.mesh_frequency,
            f"gives a mean edge of {mean:.3g} lattice spacings with radius_lattice = "
            f"{cfg.numerics.radius_lattice:g}; allowed {EDGE_RANGE[0]}-{EDGE_RANGE[1]} "
            "(paper-like: mesh_frequency ~ radius_lattice)",
        )


def _check_flow(
    cfg: RunConfig,
    u: LatticeUnits,
    box: Box,
    load: Load,
    x_rest_m: np.ndarray,
    triangles: np.ndarray,
) -> tuple[InertiaReport, float]:
    """The inertia report and the membrane stiffness (lattice units), each checked."""
    v = load.max_velocity(box, x_rest_m, triangles)
    check_mach(u.velocity(v), "load.strength", cfg.load.strength)
    # The shortest time scale: the cell's response time, or the load's own time 1/gdot where
    # the load is a flow (docs/units.md).
    cell = cfg.cell
    t_cell = response_time(cfg)
    rate = load.rate_scale()
    t_min = min(t_cell, 1.0 / rate) if rate > 0 else t_cell
    inertia = inertia_report(u, cfg.cell.radius, cfg.fluid.mu_out, min(box.size_m), t_min)
    check_inertia(inertia)
    mu_lat = u.dynamic_viscosity(cfg.fluid.mu_out)
    name, modulus = stiffest_modulus(cfg)
    stiffness = u.surface_modulus(modulus) / mu_lat
    bound = MAX_MEMBRANE_STIFFNESS[cfg.numerics.ibm_kernel]
    if stiffness > bound:
        value = cell.kprime_ratio if name == "cell.kprime_ratio" else cell.kalpha
        raise ConfigError(
            name,
            value,
            f"makes the membrane too stiff for the explicit coupling at this lattice and "
            f"time acceleration: modulus/mu = {stiffness:.3g} in lattice units (> "
            f"{bound:g} with the {cfg.numerics.ibm_kernel} kernel); lower "
            f"numerics.time_acceleration (to at most "
            f"{math.floor(u.time_acceleration * bound / stiffness):g}) or "
            "cell.kprime_ratio, or raise numerics.radius_lattice",
        )
    tau_in = u.tau(cfg.fluid.mu_in)
    if tau_in > 50:
        raise ConfigError(
            "fluid.viscosity_ratio",
            cfg.fluid.viscosity_ratio,
            f"gives tau_in = {tau_in:.3g} (> 50): lower numerics.tau",
        )
    return inertia, stiffness


def sigma_per_strength(cfg: RunConfig) -> tuple[float, str]:
    """sigma (Pa) per unit load.strength (N or 1/s) of a configuration, and how it is defined.

    Uses the solver's own load and rest mesh (what `derive` and Simulation.sigma
    evaluate), so a converted point runs at exactly the requested sigma. Every load's sigma is
    linear in its strength (MODEL.md section 7)."""
    cell, num = cfg.cell, cfg.numerics
    load = make_load(cfg.setup, 1.0, cfg.fluid.mu_out, cfg.load.fraction)
    if cfg.setup == "stretch":
        mesh = rbc_mesh(num.mesh_frequency, cell.radius, (cell.C0, cell.C1, cell.C2))
        x_rest = load.orient(np.asarray(mesh.points, dtype=np.float64))
        tri = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
        area = load.end_area(x_rest, tri)  # type: ignore[attr-defined]
        return 1.0 / area, f"F = sigma * A, A = {area * 1e12:.4g} um^2 (forced end, rest shape)"
    per = load.sigma(np.zeros((1, 3)), np.zeros((0, 3), dtype=np.int32))
    mu = cfg.fluid.mu_out
    text = {
        "shear": f"gdot = sigma / (2 mu_out), mu_out = {mu:g} Pa s",
        "fourroll": f"gdot = sigma / mu_out, mu_out = {mu:g} Pa s",
    }[cfg.setup]
    return per, text
