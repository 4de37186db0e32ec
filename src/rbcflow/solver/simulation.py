"""The coupled simulation of one red blood cell under one load, in SI.

`Simulation` builds everything from a resolved `RunConfig` (config -> units -> solver): the
derived settings, checked before any allocation (rbcflow.solver.checks: units, box, load, placed
rest mesh; cell inside the box with room for the kernel, mesh edges close to dx, lattice Mach
number, inertia under time acceleration, membrane stiffness), then the fluid
(rbcflow.solver.fluid), the membrane (rbcflow.solver.membrane) and the C++ coupled loop
(cpp/coupled). Advancing it never runs on
past an instability: the C++ loop stops at the step where it happened and this raises
`InstabilityError`. The loading/relaxation protocol is in rbcflow.driver.protocol.
"""

from __future__ import annotations

import math

import numpy as np

from rbcflow import _core
from rbcflow.config import RunConfig
from rbcflow.errors import InstabilityError
from rbcflow.solver.checks import KERNEL_WIDTH, derive
from rbcflow.solver.fluid import Fluid
from rbcflow.solver.membrane import MembraneModel, MembraneParams
from rbcflow.solver.mesh import Mesh
from rbcflow.solver.observables import shape_observables
from rbcflow.solver.units import LatticeUnits

# Volume drift beyond which a run is stopped as broken (the paper's membrane conserves volume).
MAX_VOLUME_CHANGE = 0.10
# The centring moves the cell back once its centroid is this many lattice spacings off the
# load's reference point (Simulation.hold_at_reference).
CENTRING_THRESHOLD = 0.01


class Simulation:
    """One cell, one load; lattice state plus the SI view of it."""

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        num = cfg.numerics
        # every derived setting is checked before the lattice and the membrane are allocated
        d = derive(cfg)
        self.derived = d
        self.units, self.load, self.box, self.mesh = d.units, d.load, d.box, d.mesh
        self.triangles, self.x_rest_m = d.triangles, d.x_rest_m
        self.centre = self.box.centre_lattice
        self.lattice, self.inertia, self.stiffness = d.lattice, d.inertia, d.stiffness
        u, x0, tau_in = d.units, d.x0, d.lattice.tau_in

        self.fluid = Fluid(
            self.box.shape,
            tau=num.tau,
            collision=num.collision,
            precision=num.precision,
            walls=self._walls(on=False),
        )
        self.fluid.set_tau(1, tau_in)
        self.membrane = MembraneModel(
            Mesh(x0, self.triangles),  # the rest shape, placed, is the stress-free reference
            self._membrane_params(u),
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
        # physical time at the last change of a, and the step count then: the time advances
        # by the current time unit a dt per step
        self.clock_time_s, self.clock_step = 0.0, 0
        self.volume0 = self.observables()["volume_um3"]
        self.tracked_vertex = self._pick_tracked_vertex()

    def _membrane_params(self, u: LatticeUnits) -> MembraneParams:
        cell = self.cfg.cell
        mu_m = u.membrane_viscosity(cell.mu_m)
        return MembraneParams(
            kS=u.surface_modulus(cell.kS),
            kalpha=u.surface_modulus(cell.kalpha),
            kB=u.bending_modulus(cell.kB),
            mu_s=mu_m,
            mu_d=mu_m,
            k_prime_factor=cell.kprime_ratio,
            skalak_form=cell.skalak_form,
            viscosity_frame=cell.viscosity_frame,
        )

    # ---- time acceleration ---------------------------------------------------------------------
    @property
    def time_acceleration(self) -> float:
        return self.units.time_acceleration

    def change_time_acceleration(self, a: float) -> None:
        """Run on at time acceleration ``a`` (rbcflow.solver.acceleration), the physical state
        unchanged: the fluid's velocities, pressure and viscous stresses and the SLS tensions
        go into the new time unit (r = a_new / a_old times their lattice values), the membrane
        moduli and the load are set anew from the new units (not scaled, so that a resumed run
        gets the same bits), and the clock goes on from the time reached."""
        old = self.units.time_acceleration
        if a == old:
            return
        r = a / old
        t = self.time_s
        self.fluid.rescale_time_unit(r)
        x = np.ascontiguousarray(np.asarray(self.solver.positions, dtype=np.float64)).ravel()
        self.membrane.core.rescale_viscous_state(x, r)
        self.set_time_unit(a, t, self.steps)

    def set_time_unit(self, a: float, clock_time_s: float, clock_step: int) -> None:
        """The units, moduli, load and clock of time acceleration ``a`` without touching the
        solver's state (a resumed run restores that next)."""
        self.units = self.units.with_acceleration(a)
        self.membrane.params = self._membrane_params(self.units)
        self.membrane.core.set_params(self.membrane.params.to_core())
        self.set_load(self.load_on)
        self.clock_time_s, self.clock_step = float(clock_time_s), int(clock_step)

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
        return self.clock_time_s + self.units.seconds(self.steps - self.clock_step)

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

    # ---- centring ---------------------------------------------------------------------------
    @property
    def centring(self) -> bool:
        """Whether the cell is held at its load's reference point (load.centring)."""
        mode = self.cfg.load.centring
        return mode == "on" or (mode == "auto" and self.cfg.setup == "fourroll")

    def reference_point_um(self) -> np.ndarray:
        """Where the load wants the cell's centroid: the box's centre, which is the four-roll
        mill's stagnation point, the shear's plane of zero velocity and the stretching's middle
        (the set-up puts the cell there)."""
        return 1e6 * (self.centre + 0.5) * self.units.dx

    def hold_at_reference(self, sample: dict[str, float]) -> float:
        """Translate the membrane back onto the reference point, within its deformation plane,
        where the sample's centroid is more than CENTRING_THRESHOLD lattice spacings off it;
        returns the length moved (um, 0 where nothing moved).

        The four-roll mill's stagnation point is a saddle (MODEL.md section 7): an offset along
        the extension axis grows like exp(gdot t), so round-off or a lattice asymmetry would
        carry the cell off over a long loading; experiments hold the cell with feedback. A rigid
        translation changes no membrane force (each depends on the vertices' relative
        positions, and the SLS state on the reference triangles) and no observable of the shape;
        it moves the cell relative to the fluid by at most the threshold per sample, a
        disturbance of the flow near the membrane that is one-hundredth of a lattice spacing.
        Below the threshold nothing is touched, so a run in which no drift starts keeps its bits.
        """
        names = ("centroid_x_um", "centroid_y_um", "centroid_z_um")
        offset = np.array([sample[k] for k in names]) - self.reference_point_um()
        in_plane = np.zeros(3)
        for axis in self.load.plane:
            in_plane[axis] = offset[axis]
        length = float(np.linalg.norm(in_plane))
        dx_um = 1e6 * self.units.dx
        if length <= CENTRING_THRESHOLD * dx_um:
            return 0.0
        x = np.asarray(self.solver.positions)
        x -= in_plane / dx_um
        self.solver.classify()
        return length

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
        return self.derived.sigma_Pa
