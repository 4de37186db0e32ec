"""The coupled simulation of one red blood cell under one load, in SI.

`Simulation` builds everything from a resolved `RunConfig` (config -> units -> solver): the lattice
(rbcflow.units), the box and the load (rbcflow.loads), the mesh and membrane (rbcflow.mesh,
rbcflow.membrane), the fluid (rbcflow.fluid) and the C++ coupled loop (cpp/coupled). It validates
every derived setting before any work: cell inside the box with room for the kernel, mesh edges
close to dx, lattice Mach number, and inertia under time acceleration. Advancing it never runs on
past an instability: the C++ loop stops at the step where it happened and this raises
`InstabilityError`. The loading/relaxation protocol is in rbcflow.protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rbcflow import _core
from rbcflow.config import RunConfig
from rbcflow.errors import ConfigError, InstabilityError
from rbcflow.fluid import Fluid
from rbcflow.loads import Box, Load, make_load
from rbcflow.membrane import MembraneModel, MembraneParams
from rbcflow.mesh import Mesh, rbc_mesh
from rbcflow.observables import shape_observables
from rbcflow.units import LatticeUnits, check_inertia, check_mach, inertia_report

KERNEL_WIDTH = {"peskin2": 2, "peskin3": 3, "peskin4": 4}
# Mean mesh edge length allowed, in lattice spacings (IBM needs edges ~ dx: much longer edges let
# fluid leak through the membrane, much shorter ones waste vertices and stiffen the time step).
EDGE_RANGE = (0.4, 2.0)
# Volume drift beyond which a run is stopped as broken (the paper's membrane conserves volume).
MAX_VOLUME_CHANGE = 0.10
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


class Simulation:
    """One cell, one load; lattice state plus the SI view of it."""

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        num, cell, fluid = cfg.numerics, cfg.cell, cfg.fluid
        self.units = LatticeUnits.from_cell(
            cell.radius, num.radius_lattice, fluid.mu_out, fluid.rho, num.tau, num.time_acceleration
        )
        u = self.units
        self.load: Load = make_load(cfg.setup, cfg.load.strength, fluid.mu_out, cfg.load.fraction)
        self.box = Box.from_size(cfg.box.size, u.dx)

        mesh = rbc_mesh(num.mesh_frequency, cell.radius, (cell.C0, cell.C1, cell.C2))
        self.mesh = mesh
        self.triangles = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
        self.x_rest_m = self.load.orient(np.asarray(mesh.points, dtype=np.float64))
        self.centre = self.box.centre_lattice
        x0 = self.x_rest_m / u.dx + self.centre
        self._check_geometry(x0)

        tau_in = u.tau(fluid.mu_in)
        self.lattice = Lattice(
            self.box.shape, u.dx, u.time_unit, num.tau, tau_in, u.time(cfg.elastic_time)
        )
        self._check_flow()

        self.fluid = Fluid(
            self.box.shape,
            tau=num.tau,
            collision=num.collision,
            precision=num.precision,
            walls=self._walls(on=False),
        )
        self.fluid.set_tau(1, tau_in)
        mu_m = u.membrane_viscosity(cell.mu_m)
        self.membrane = MembraneModel(
            Mesh(x0, self.triangles),  # the rest shape, placed, is the stress-free reference
            MembraneParams(
                kS=u.surface_modulus(cell.kS),
                kalpha=u.surface_modulus(cell.kalpha),
                kB=u.bending_modulus(cell.kB),
                mu_s=mu_m,
                mu_d=mu_m,
                k_prime_factor=cell.kprime_ratio,
                skalak_form=cell.skalak_form,
            ),
        )
        solver_cls = (
            _core.coupled.CoupledSolver64
            if num.precision == "fp64"
            else _core.coupled.CoupledSolver32
        )
        self.solver = solver_cls(
            self.fluid.core,
            self.membrane.core,
            self.triangles,
            np.ascontiguousarray(x0),
            KERNEL_WIDTH[num.ibm_kernel],
            self.load.wall_velocities(self.box) is not None,
            num.classify_every,
        )
        self.load_on = False
        self.volume0 = self.observables()["volume_um3"]
        self.tracked_vertex = self._pick_tracked_vertex()

    # ---- validation of derived settings ------------------------------------------------------
    def _check_geometry(self, x0: np.ndarray) -> None:
        kernel = KERNEL_WIDTH[self.cfg.numerics.ibm_kernel]
        lo, hi = x0.min(axis=0), x0.max(axis=0)
        margin = 0.5 * kernel + 1.0
        names = "xyz"
        walls = self.load.wall_velocities(self.box) is not None
        for axis in range(3):
            n = self.box.shape[axis]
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
                    [s for s in self.cfg.box.size],
                    f"the cell ({(hi[axis] - lo[axis]) * self.units.dx * 1e6:.3g} um along "
                    f"{names[axis]}) does not fit in {what} with room for the {kernel}-point "
                    "kernel; enlarge the box or refine the lattice",
                )
        edges = np.asarray(self.mesh.edges)
        lengths = np.linalg.norm(x0[edges[:, 0]] - x0[edges[:, 1]], axis=1)
        mean = float(lengths.mean())
        if not EDGE_RANGE[0] <= mean <= EDGE_RANGE[1]:
            raise ConfigError(
                "numerics.mesh_frequency",
                self.cfg.numerics.mesh_frequency,
                f"gives a mean edge of {mean:.3g} lattice spacings with radius_lattice = "
                f"{self.cfg.numerics.radius_lattice:g}; allowed {EDGE_RANGE[0]}-{EDGE_RANGE[1]} "
                "(paper-like: mesh_frequency ~ radius_lattice)",
            )

    def _check_flow(self) -> None:
        u = self.units
        v = self.load.max_velocity(self.box, self.x_rest_m, self.triangles)
        check_mach(u.velocity(v), "load.strength", self.cfg.load.strength)
        # The cell's response time: the fluid's and the membrane's dissipation against the
        # small-strain shear modulus G of the chosen elastic law (kS for Barthes-Biesel, kS/3 for
        # the paper's printed form; docs/membrane.md), (mu_out r + mu_m) / G; the load's own time
        # 1/gdot where the load is a flow (docs/units.md).
        cell = self.cfg.cell
        law = MembraneParams(kS=cell.kS, kalpha=cell.kalpha, skalak_form=cell.skalak_form)
        t_cell = self.cfg.response_time
        rate = self.load.rate_scale()
        t_min = min(t_cell, 1.0 / rate) if rate > 0 else t_cell
        self.inertia = inertia_report(
            u, self.cfg.cell.radius, self.cfg.fluid.mu_out, min(self.box.size_m), t_min
        )
        check_inertia(self.inertia)
        # The explicit coupling's stiffest small-strain modulus: the law's area modulus K (the
        # shear modulus is always the smaller), or the SLS spring k' when mu_m > 0 (the Maxwell
        # branch answers a fast strain with k' on top of the elastic law).
        mu_lat = u.dynamic_viscosity(self.cfg.fluid.mu_out)
        stiff = {"cell.kalpha": law.area_modulus()}
        if cell.mu_m > 0:
            stiff["cell.kprime_ratio"] = cell.kprime
        name, modulus = max(stiff.items(), key=lambda kv: kv[1])
        self.stiffness = u.surface_modulus(modulus) / mu_lat
        bound = MAX_MEMBRANE_STIFFNESS[self.cfg.numerics.ibm_kernel]
        if self.stiffness > bound:
            value = cell.kprime_ratio if name == "cell.kprime_ratio" else cell.kalpha
            raise ConfigError(
                name,
                value,
                f"makes the membrane too stiff for the explicit coupling at this lattice and "
                f"time acceleration: modulus/mu = {self.stiffness:.3g} in lattice units (> "
                f"{bound:g} with the {self.cfg.numerics.ibm_kernel} kernel); lower "
                f"numerics.time_acceleration (to at most "
                f"{math.floor(u.time_acceleration * bound / self.stiffness):g}) or "
                "cell.kprime_ratio, or raise numerics.radius_lattice",
            )
        tau_in = u.tau(self.cfg.fluid.mu_in)
        if tau_in > 50:
            raise ConfigError(
                "fluid.viscosity_ratio",
                self.cfg.fluid.viscosity_ratio,
                f"gives tau_in = {tau_in:.3g} (> 50): lower numerics.tau",
            )

    # ---- load switching ------------------------------------------------------------------------
    def _walls(self, on: bool) -> dict[str, tuple[float, float, float]] | None:
        w = self.load.wall_velocities(self.box)
        if w is None:
            return None
        lo, hi = (self.units.velocity(1.0) * np.asarray(v) for v in w)
        if not on:
            lo, hi = 0 * lo, 0 * hi
        return {"lower": tuple(lo), "upper": tuple(hi)}

    def set_load(self, on: bool, switch: bool = False) -> None:
        """Put the load on (loading) or off (relaxation).

        ``switch`` marks the actual switching instant (t = 0 of the loading, the release); with
        load.far_field = "instant" the load's undisturbed flow is then added to (removed from)
        the fluid, as it appears (vanishes) at once in the Stokes limit. Without it (a resumed
        run restoring its state) only the boundary conditions and forces are set.
        """
        u = self.units
        far = self.load.far_field_velocity(self.box)
        if switch and far is not None and self.cfg.load.far_field == "instant":
            self.fluid.add_velocity((1.0 if on else -1.0) * u.velocity(1.0) * far)
        fext = self.solver.external_forces
        forces = self.load.vertex_forces(self.x_rest_m, self.triangles)
        fext[...] = 0.0 if (forces is None or not on) else u.force(1.0) * forces
        walls = self._walls(on)
        if walls is not None:
            self.fluid.core.set_walls_z(True, walls["lower"], walls["upper"])
        body = self.load.body_force(self.box)
        if body is not None and on:
            lam = self.cfg.fluid.viscosity_ratio
            self.solver.set_body_force(u.force_density(1.0) * body.ravel(), 1.0, lam)
        elif body is not None:
            self.solver.clear_body_force()
        self.load_on = on

    # ---- time stepping ---------------------------------------------------------------------
    @property
    def steps(self) -> int:
        return int(self.solver.steps)

    @property
    def time_s(self) -> float:
        return self.units.seconds(self.steps)

    def advance(self, n: int) -> None:
        done, code, max_mach = self.solver.run(int(n))
        if code != 0:
            step = self.steps
            reason = _core.coupled.STOP_CODES[code]
            raise InstabilityError(
                f"simulation unstable at t = {self.time_s:.6g} s: {reason} "
                f"(max lattice Mach {max_mach:.3g}); lower the load, time_acceleration or tau",
                step=step,
            )

    # ---- observables -----------------------------------------------------------------------
    def positions_m(self) -> np.ndarray:
        """Vertex positions in metres, relative to the box origin."""
        return (np.asarray(self.solver.positions) + 0.5) * self.units.dx

    def _pick_tracked_vertex(self) -> int:
        # A rim vertex: farthest from the centroid along the second axis of the deformation plane.
        x = np.asarray(self.solver.positions)
        b = self.load.plane[1]
        return int(np.argmax(x[:, b] - x[:, b].mean()))

    def observables(self) -> dict[str, float]:
        a, b = self.load.plane
        names = "xyz"
        rec = shape_observables(
            self.positions_m(),
            self.triangles,
            caliper_axes={"axial": names[a], "transverse": names[b]},
            tracked_vertex=getattr(self, "tracked_vertex", 0),
            plane=names[b] + names[a],
        )
        um = 1e6
        semi = sorted(rec["semi_axes"], reverse=True)
        centroid = rec["centroid"]
        obs = {
            "D": float(rec["D"]),
            "a1_um": um * semi[0],
            "a2_um": um * semi[1],
            "a3_um": um * semi[2],
            "caliper_axial_um": um * rec["caliper_axial"],
            "caliper_transverse_um": um * rec["caliper_transverse"],
            "area_um2": um**2 * rec["area"],
            "volume_um3": um**3 * rec["volume"],
            "centroid_x_um": um * centroid[0],
            "centroid_y_um": um * centroid[1],
            "centroid_z_um": um * centroid[2],
            "phi_rad": float(rec["phi"]),
        }
        if hasattr(self, "volume0"):
            change = abs(obs["volume_um3"] / self.volume0 - 1.0)
            if not math.isfinite(change) or change > MAX_VOLUME_CHANGE:
                raise InstabilityError(
                    f"cell volume changed by {100 * change:.3g} % "
                    f"(> {100 * MAX_VOLUME_CHANGE:g} %)",
                    step=self.steps,
                )
        return obs

    def sigma(self) -> float:
        return self.load.sigma(self.x_rest_m, self.triangles)
