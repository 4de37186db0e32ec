"""A time acceleration that changes during a run (rbcflow.solver.acceleration).

Changing a from a1 to a2 = r a1 changes the time unit, not the physics: right after the change
every SI quantity is what it was (velocities, pressure, viscous stresses, SLS tensions, forces,
the clock), and a round trip a1 -> a2 -> a1 gives the state back to round-off. Over a stretch
of physical time, a run that doubles a halfway lands where a run at fixed a lands, up to the
inertia a adds (Re_p grows with a; docs/units.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rbcflow.config import load_config
from rbcflow.errors import ConfigError
from rbcflow.solver.acceleration import grid_above, grid_floor
from rbcflow.solver.checks import derive
from rbcflow.solver.fluid import C, Fluid
from rbcflow.solver.membrane import MembraneModel, MembraneParams
from rbcflow.solver.mesh import Mesh
from rbcflow.solver.shapes import rbc_mesh
from rbcflow.solver.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TINY_SHEAR = [
    "numerics.radius_lattice=4",
    "numerics.mesh_frequency=4",
    "numerics.precision=fp64",
    "box.size=[14e-6, 8e-6, 16e-6]",
    "load.strength=40",
]


def test_grid_rounds_down_onto_round_values() -> None:
    assert [grid_floor(a) for a in (1, 1.19, 1.2, 7.9, 8, 9.99, 10, 133, 396, 1000)] == [
        1, 1, 1.2, 6, 8, 8, 10, 120, 300, 1000,
    ]  # fmt: skip
    assert [grid_above(a) for a in (1, 1.2, 8, 9.5, 10, 120, 800)] == [
        1.2, 1.5, 10, 10, 12, 150, 1000,
    ]  # fmt: skip
    for a in np.geomspace(1, 999, 200):
        assert grid_floor(a) <= a < grid_above(a) <= 1.26 * grid_floor(a) * 1.0001 + 1e-9 or (
            grid_above(a) / grid_floor(a) <= 1.34  # 1.5 -> 2, 2.5 -> 3 and 3 -> 4 are wider
        )


@pytest.mark.parametrize(
    "value,expected",
    [("auto", "auto"), ([2, 30], (2.0, 30.0)), (7, 7.0), ("7", 7.0)],
)
def test_time_acceleration_takes_a_number_auto_or_a_range(value, expected) -> None:
    cfg = load_config(
        EXAMPLES / "shear.toml",
        [
            f"numerics.time_acceleration={value!r}"
            if isinstance(value, str)
            else f"numerics.time_acceleration={value}"
        ],
    )
    assert cfg.numerics.time_acceleration == expected
    assert cfg.numerics.adaptive_acceleration == (not isinstance(expected, float))
    # the resolved configuration reads back to the same setting
    again = type(cfg).from_dict(cfg.to_dict())
    assert again.numerics.time_acceleration == expected


@pytest.mark.parametrize("value", ['"fast"', "[30, 2]", "[0.5, 10]", "[1, 2, 3]", '["a", 2]'])
def test_a_bad_time_acceleration_is_one_clear_error(value: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_config(EXAMPLES / "shear.toml", [f"numerics.time_acceleration={value}"])
    assert "numerics.time_acceleration" in str(exc.value)
    assert "\n" not in str(exc.value)


def test_auto_starts_where_the_fixed_bound_is_and_caps_at_the_stiffness() -> None:
    """mu_m = 0: the start is the inertia bound at t_cell (5.29 at R = 8, what the paper sweep's
    fixed a = 5 was chosen from), and no time scale lets a past the stiffness bound (396)."""
    cfg = load_config(
        EXAMPLES / "shear.toml",
        ["cell.mu_m=0", "load.strength=10", 'numerics.time_acceleration="auto"'],
    )
    d = derive(cfg)
    lim = d.acceleration
    print(lim.describe())
    assert d.units.time_acceleration == 5.0 == lim.start
    assert lim.a_inertia(lim.t_cell_s) == pytest.approx(5.29, rel=0.01)
    assert lim.a_stiffness == pytest.approx(396, rel=0.01)
    assert lim.choose(10.0) == 300  # grid value below 396
    assert lim.choose(1e-3) == grid_floor(lim.a_inertia(1e-3))
    assert lim.choose(1e-9) == 1.0  # never below the range's lo = 1
    ranged = load_config(
        EXAMPLES / "shear.toml",
        ["cell.mu_m=0", "load.strength=10", "numerics.time_acceleration=[2, 30]"],
    )
    assert derive(ranged).acceleration.choose(10.0) == 30


def test_with_membrane_viscosity_the_switch_starts_from_the_fluid_only_time() -> None:
    """mu_m > 0: a fixed a is checked with t_cell = (mu_out r + mu_m) / G (30.9 ms), but right
    after a switch the SLS spring k' answers on the fluid-only time mu_out r / G (0.885 ms): the
    adaptive a starts there, at the mu_m = 0 value, not at the stiffness cap."""
    base = ["load.strength=10", 'numerics.time_acceleration="auto"']
    lim = derive(load_config(EXAMPLES / "shear.toml", base)).acceleration
    lim0 = derive(load_config(EXAMPLES / "shear.toml", ["cell.mu_m=0", *base])).acceleration
    assert lim.t_fast_s == pytest.approx(lim0.t_cell_s, rel=1e-12) == lim0.t_fast_s
    assert lim.t_cell_s == pytest.approx(lim.t_fast_s * (1 + 1.59e-7 / (1.2e-3 * 3.91e-6)))
    assert lim.switch_time_scale(True) == lim.t_fast_s == lim.switch_time_scale(False)
    assert lim.start == lim0.start == 5.0
    assert lim.choose(lim.static_time_scale(True)) == 120  # the stiffness cap (133 at R = 8)


def _moments(f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Density, momentum and the second moment Pi_ab of populations (19, ...)."""
    c = C.astype(float)
    rho = f.sum(axis=0)
    j = np.einsum("qa,q...->...a", c, f)
    pi = np.einsum("qa,qb,q...->...ab", c, c, f)
    return rho, j, pi


def test_fluid_rescale_scales_velocity_pressure_and_viscous_stress_by_r() -> None:
    """A decaying shear wave (non-equilibrium populations everywhere): after rescaling by r the
    velocity, the density's departure from 1 and the non-equilibrium stress are r times what
    they were (to round-off), and r then 1/r gives the populations back."""
    n = 12
    fl = Fluid((n, n, n), tau=0.9, precision="fp64")
    x = np.arange(n)
    u = np.zeros((n, n, n, 3))
    u[..., 0] = 0.02 * np.sin(2 * np.pi * x / n)[None, None, :]
    u[..., 1] = 0.01 * np.cos(2 * np.pi * x / n)[:, None, None]
    fl.init_equilibrium(1.0 + 1e-3 * np.cos(2 * np.pi * x / n)[None, :, None], u)
    fl.step(7)
    f0 = fl.populations()
    rho0, u0 = fl.macroscopic()
    r = 2.5
    fl.rescale_time_unit(r)
    rho1, u1 = fl.macroscopic()
    np.testing.assert_allclose(u1, r * u0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(rho1 - 1, r * (rho0 - 1), rtol=0, atol=1e-13)

    def neq_stress(f, rho, uu):
        cu = np.einsum("qa,xyza->qxyz", C.astype(float), uu)
        u2 = (uu**2).sum(axis=-1)
        w = np.array([1 / 3] + [1 / 18] * 6 + [1 / 36] * 12)[:, None, None, None]
        feq = w * rho * (1 + 3 * cu + 4.5 * cu**2 - 1.5 * u2)
        return _moments(f - feq)[2]

    p0 = neq_stress(f0, rho0, u0)
    p1 = neq_stress(fl.populations(), rho1, u1)
    scale = np.abs(p0).max()
    print(f"largest non-equilibrium stress {scale:.3g}; after x{r}: {np.abs(p1).max():.3g}")
    assert scale > 1e-6  # the wave is decaying: there is a viscous stress to scale
    np.testing.assert_allclose(p1, r * p0, rtol=0, atol=1e-10 * scale)
    fl.rescale_time_unit(1 / r)
    np.testing.assert_allclose(fl.populations(), f0, rtol=0, atol=1e-14)


def test_sls_state_rescale_keeps_the_tensions_and_the_strain_rate_in_si() -> None:
    mesh = rbc_mesh(3, 3.91e-6, (0.81e-6 / 3.91e-6, 7.83 / 3.91, -4.39 / 3.91))
    pts = np.asarray(mesh.points) / 1e-6
    params = MembraneParams(kS=1.0, kalpha=50.0, kB=0.0, mu_s=20.0, mu_d=20.0)
    m = MembraneModel(Mesh(pts, mesh.triangles), params)
    rng = np.random.default_rng(3)
    x = pts.copy()
    for _ in range(5):  # a few steps of a random deformation: state everywhere
        x = x + 0.01 * rng.standard_normal(x.shape)
        m.viscous_forces_step(x, 1.0)
    # the solver then moves the vertices: E at the new positions minus E_prev is the strain
    # increment of the step just made
    x = x + 0.01 * rng.standard_normal(x.shape)
    s0 = m.viscous_state().reshape(-1, 7)
    r = 3.0
    m.core.rescale_viscous_state(np.ascontiguousarray(x).ravel(), r)
    s1 = m.viscous_state().reshape(-1, 7)
    np.testing.assert_allclose(s1[:, 3:], r * s0[:, 3:], rtol=1e-14, atol=0)
    # E - E_prev, the next step's strain increment, is r times the last one
    g = _green(x, np.asarray(mesh.triangles), pts)
    np.testing.assert_allclose(g - s1[:, :3], r * (g - s0[:, :3]), rtol=0, atol=1e-10)
    assert np.abs(g - s0[:, :3]).max() > 1e-4


def _green(x: np.ndarray, tri: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Green strain (xx, xy, yy) of each triangle in its reference frame (triangle_frame.hpp)."""
    out = np.empty((len(tri), 3))
    for t, (i0, i1, i2) in enumerate(tri):
        e1, e2 = ref[i1] - ref[i0], ref[i2] - ref[i0]
        a = np.linalg.norm(e1)
        b1 = e2 @ e1 / a
        b2 = np.linalg.norm(e2 - b1 * e1 / a)
        inv = np.array([[1 / a, -b1 / (a * b2)], [0.0, 1 / b2]])
        u = np.stack([x[i1] - x[i0], x[i2] - x[i0]], axis=1)  # 3 x 2
        f = u @ inv
        g = f.T @ f
        out[t] = 0.5 * (g[0, 0] - 1), 0.5 * g[0, 1], 0.5 * (g[1, 1] - 1)
    return out


def _si_velocity(sim: Simulation) -> np.ndarray:
    u = sim.units
    return sim.fluid.velocity() * u.dx / u.time_unit


def test_changing_a_keeps_the_si_state_and_a_round_trip_is_identity() -> None:
    cfg = load_config(EXAMPLES / "shear.toml", TINY_SHEAR)
    sim = Simulation(cfg)
    sim.set_load(True, switch=True)
    sim.advance(400)
    t0, v0 = sim.time_s, _si_velocity(sim)
    x = np.asarray(sim.solver.positions).copy()
    f0 = sim.membrane.elastic_forces(x)[0] * sim.units.newton(1.0)
    s0 = sim.membrane.viscous_state()
    a1 = sim.time_acceleration
    sim.change_time_acceleration(2.5 * a1)
    assert sim.time_s == t0
    np.testing.assert_allclose(_si_velocity(sim), v0, rtol=0, atol=1e-12 * np.abs(v0).max())
    f1 = sim.membrane.elastic_forces(x)[0] * sim.units.newton(1.0)
    np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-12 * np.abs(f0).max())
    sim.change_time_acceleration(a1)
    np.testing.assert_allclose(_si_velocity(sim), v0, rtol=0, atol=1e-12 * np.abs(v0).max())
    np.testing.assert_allclose(sim.membrane.viscous_state(), s0, rtol=0, atol=1e-14)


def test_doubling_a_halfway_lands_where_the_fixed_a_run_lands() -> None:
    """Two runs over the same physical time: one at a1 throughout, one at 2 a1 for its second
    half. The cell's shape (D, the calipers) and the fluid agree to a small part of how much
    they changed over that half: the rescaling carries the state across without a jolt."""
    cfg = load_config(EXAMPLES / "shear.toml", TINY_SHEAR)
    runs = []
    for double in (False, True):
        sim = Simulation(cfg)
        sim.set_load(True, switch=True)
        sim.advance(600)
        mid = sim.observables()["D"]
        if double:
            sim.change_time_acceleration(2 * sim.time_acceleration)
            sim.advance(300)
        else:
            sim.advance(600)
        runs.append((sim.time_s, sim.observables(), _si_velocity(sim), mid))
    (ta, oa, va, mid), (tb, ob, vb, _) = runs
    assert tb == pytest.approx(ta, rel=1e-12)
    change = abs(oa["D"] - mid)
    diff = abs(oa["D"] - ob["D"])
    dv = np.abs(va - vb).max() / np.abs(va).max()
    print(
        f"D: {mid:.5g} -> {oa['D']:.5g} (fixed a), {ob['D']:.5g} (doubled); "
        f"|dD| = {diff:.3g} = {diff / change:.3g} of the change; fluid {dv:.3g} relative"
    )
    assert change > 0
    # measured 1.4e-4 of the change of D and 4e-4 of the fluid's velocity (R = 4, a = 5 -> 10):
    # the coarser time step of the second half and the inertia the doubled a adds; a state
    # carried across wrongly (a missing factor r anywhere) gives differences of order 1
    assert diff < 0.01 * change
    assert dv < 0.005
    assert math.isfinite(ob["D"])
