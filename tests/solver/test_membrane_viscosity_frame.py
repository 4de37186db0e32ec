"""The frame of the SLS viscous law (cell.viscosity_frame, docs/membrane.md "The frame of the
viscous law"): the dissipation of a pre-stretched patch against that of the current surface,
the current-frame Maxwell branch, the fused path and the configuration key. Each check prints its
measured numbers."""

import numpy as np
import pytest

from rbcflow.config import load_config
from rbcflow.errors import ConfigError
from rbcflow.solver.membrane import MembraneModel, MembraneParams
from rbcflow.validation import membrane as vm
from rbcflow.validation.membrane_patch import membrane_patch, patch_core, viscous_power

STRETCHES = (1.0, 1.5, 2.0)
# Current-frame tolerance: Edot is a backward difference while the velocity is taken at the new
# time level (relative error ~ rate dt = 1e-6), and the Maxwell branch lags its viscous limit by
# ~ rate mu/k' = 1e-8; measured |ratio - 1| <= 5e-7. 1e-4 leaves room for neither to matter.
TOL_CURRENT = 1e-4


def _table(mode, lateral, **kw):
    rows = {}
    for frame in ("current", "reference"):
        rows[frame] = [viscous_power(frame, lam, mode, lateral=lateral, **kw) for lam in STRETCHES]
        ratios = "  ".join(f"{r['ratio']:.6f}" for r in rows[frame])
        print(f"{mode:9s} lateral={lateral:4s} {frame:9s} P/P_exact, lambda {STRETCHES}: {ratios}")
    return rows


@pytest.mark.parametrize("lateral", ["area", "free"])
@pytest.mark.parametrize("mode", ["shear", "extension"])
def test_viscous_power_of_a_prestretched_patch(mode, lateral):
    # Held at F0 = diag(lambda, 1/lambda) (area kept) or diag(lambda, 1), deformed at the current
    # rate g D: the current surface dissipates P = 2 mu_s D:D A = mu_s g^2 A (tr D = 0;
    # mu_d = mu_s).
    rows = _table(mode, lateral)
    for r in rows["current"]:
        assert abs(r["ratio"] - 1.0) < TOL_CURRENT
    ref = rows["reference"]
    # the reference-frame law is exact at lambda = 1 ...
    assert abs(ref[0]["ratio"] - 1.0) < TOL_CURRENT
    # ... and dissipates A0 tau(Edot) : Edot with Edot = F^T D F at any lambda (this checks the
    # measurement itself on that law): its excess is a law, not a discretisation error
    for r in ref:
        assert r["measured"] == pytest.approx(r["reference_law"], rel=TOL_CURRENT)
    # The finding: at lambda = 2 the reference law over-dissipates by [(a^2 + b^2)^2 + (a^2 -
    # b^2)^2] / (4 a b) for the rate along the stretch (8.03 area kept, 4.25 free) and by J = a b
    # for the shear on the principal axes (1 area kept, 2 free).
    expected = {
        ("extension", "area"): 8.03,
        ("extension", "free"): 4.25,
        ("shear", "area"): 1.0,
        ("shear", "free"): 2.0,
    }[(mode, lateral)]
    assert ref[-1]["ratio"] == pytest.approx(expected, rel=1e-3)
    if mode == "extension":
        assert ref[-1]["ratio"] > 4.0


@pytest.mark.parametrize("lateral", ["area", "free"])
def test_area_dilation_is_mu_d_s_alone_in_the_current_frame(lateral):
    # D = (g/2) I: the current surface dissipates mu_d g^2 A (mu_d = 2 mu_s, to tell them apart).
    rows = _table("dilation", lateral, mu_s=1.0, mu_d=2.0)
    for r in rows["current"]:
        assert abs(r["ratio"] - 1.0) < TOL_CURRENT
    assert rows["reference"][-1]["ratio"] > 3.0  # 6.27 (area kept), 3.69 (free)
    # With mu_d = 0 the current shear branch carries no isotropic tension: no dissipation in a
    # pure dilation. The reference law dissipates through mu_s, since Edot = F^T D F has a
    # deviator in its frame once the pre-stretch is anisotropic.
    cur = viscous_power("current", 2.0, "dilation", lateral=lateral, mu_s=1.0, mu_d=0.0)
    ref = viscous_power("reference", 2.0, "dilation", lateral=lateral, mu_s=1.0, mu_d=0.0)
    print(f"dilation, mu_d = 0, lambda = 2: P current {cur['measured']:.3g}, "
          f"reference {ref['measured']:.3g} (its law: {ref['reference_law']:.3g})")  # fmt: skip
    assert abs(cur["measured"]) < 1e-12 * ref["measured"]
    assert ref["measured"] == pytest.approx(ref["reference_law"], rel=TOL_CURRENT)


def test_current_frame_maxwell_branch_relaxes_with_k_prime_over_mu():
    # Step of shear on a patch pre-stretched by 1.5, then held: the stored tensions decay by
    # 1/(1 + k' dt/mu) per backward-Euler step, the shear branch stays deviatoric in the current
    # metric (C : S_s = 0) and at lambda = 1 the two laws advance the same state (to rounding).
    pts, tri = membrane_patch(3)
    kp, mu_s, mu_d, dt = 2.0, 1.0, 0.5, 0.1
    core = patch_core(pts, tri, kS=1.0, kalpha=0.0, kB=0.0, mu_s=mu_s, mu_d=mu_d,
                      k_prime_factor=kp, viscosity_frame="current")  # fmt: skip
    f = np.zeros_like(pts)
    f0 = np.diag([1.5, 1 / 1.2, 1.0])
    core.viscous_forces_step(np.ascontiguousarray(pts @ f0.T), dt, f)
    step = np.array([[1.0, 0.02, 0.0], [0.01, 1.01, 0.0], [0.0, 0.0, 1.0]]) @ f0
    x = np.ascontiguousarray(pts @ step.T)
    core.viscous_forces_step(x, dt, f)
    s = np.empty(core.viscous_state_size())
    core.get_viscous_state(s)
    s0 = s.reshape(-1, 7).copy()
    core.viscous_forces_step(x, dt, f)
    core.get_viscous_state(s)
    s1 = s.reshape(-1, 7)
    decay_s = s1[:, 3:6] / s0[:, 3:6]
    decay_p = s1[:, 6] / s0[:, 6]
    print(f"held step: shear decay {decay_s.min():.12f}..{decay_s.max():.12f} "
          f"(1/(1 + k'dt/mu_s) = {1 / (1 + kp * dt / mu_s):.12f}), p decay {decay_p.max():.12f} "
          f"(1/(1 + k'dt/mu_d) = {1 / (1 + kp * dt / mu_d):.12f})")  # fmt: skip
    assert np.allclose(decay_s, 1 / (1 + kp * dt / mu_s), rtol=1e-10)
    assert np.allclose(decay_p, 1 / (1 + kp * dt / mu_d), rtol=1e-10)
    # C : S_s = 0 per triangle, C = I + 2 E_prev
    e = s1[:, :3]
    c = np.column_stack([1 + 2 * e[:, 0], 2 * e[:, 1], 1 + 2 * e[:, 2]])
    trace = c[:, 0] * s1[:, 3] + 2 * c[:, 1] * s1[:, 4] + c[:, 2] * s1[:, 5]
    assert np.abs(trace).max() < 1e-12 * np.abs(s1[:, 3:6]).max()

    # small strain: the two frames agree to the strain's order
    out = {}
    for frame in ("reference", "current"):
        core = patch_core(pts, tri, kS=1.0, kalpha=0.0, kB=0.0, mu_s=mu_s, mu_d=mu_d,
                          k_prime_factor=kp, viscosity_frame=frame)  # fmt: skip
        f = np.zeros_like(pts)
        for n in range(1, 6):
            u = np.eye(3) + 1e-6 * n * np.array([[1.0, 0.5, 0.0], [0.2, -0.3, 0.0], [0, 0, 0]])
            f[:] = 0.0
            core.viscous_forces_step(np.ascontiguousarray(pts @ u.T), dt, f)
        out[frame] = f.copy()
    rel = np.abs(out["current"] - out["reference"]).max() / np.abs(out["reference"]).max()
    print(f"small strain (1e-6): current vs reference forces differ by {rel:.2e}")
    assert rel < 1e-4


def test_fused_step_forces_equal_the_two_call_path_in_the_current_frame():
    m = vm._unit_rbc(6)
    x = vm._random_deformation(m.points, np.random.default_rng(0), 0.02)
    p = MembraneParams(kS=1.0, kalpha=50.0, kB=0.1, mu_s=1.0, mu_d=2.0, viscosity_frame="current")
    fused, split = MembraneModel(m, p), MembraneModel(m, p)
    load = np.random.default_rng(3).normal(size=x.shape)
    worst = 0.0
    for step in range(3):
        xs = x * (1.0 + 0.01 * step)
        f_fused = np.empty_like(xs)
        fused.core.step_forces(xs, 0.1, load, f_fused)
        f_split, _ = split.elastic_forces(xs)
        split.viscous_forces_step(xs, 0.1, f_split)
        f_split += load
        worst = max(worst, np.abs(f_fused - f_split).max() / np.abs(f_split).max())
        s_f, s_s = fused.viscous_state(), split.viscous_state()
        assert np.abs(s_f - s_s).max() <= 1e-14 * np.abs(s_s).max()
    # and the frame does change the forces of this (large) deformation
    ref_params = MembraneParams(kS=1.0, kalpha=50.0, kB=0.1, mu_s=1.0, mu_d=2.0,
                                viscosity_frame="reference")  # fmt: skip
    ref = MembraneModel(m, ref_params)
    f_ref = ref.viscous_forces_step(x, 0.1)
    f_cur = MembraneModel(m, p).viscous_forces_step(x, 0.1)
    print(f"fused vs two-call (current frame): {worst:.2e}; current vs reference viscous forces "
          f"{np.abs(f_cur - f_ref).max() / np.abs(f_ref).max():.3g}")  # fmt: skip
    assert worst < 1e-13
    assert not np.allclose(f_cur, f_ref)


def test_viscosity_frame_key():
    base: list[str] = []
    assert load_config(None, base).cell.viscosity_frame == "current"
    assert MembraneParams().viscosity_frame == "current"
    cfg = load_config(None, [*base, "cell.viscosity_frame=reference"])
    assert cfg.cell.viscosity_frame == "reference"
    with pytest.raises(ConfigError, match="viscosity_frame"):
        load_config(None, [*base, "cell.viscosity_frame=spatial"])
    with pytest.raises(ConfigError, match="viscosity_frame"):
        MembraneParams(viscosity_frame="spatial")
