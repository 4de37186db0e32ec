"""The pre-run model of a run's phases and steps (rbcflow.driver.duration, rbcflow.driver.cost)
against measured runs: the committed studies and an adaptive run replayed through the controller."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rbcflow
from rbcflow.config import load_config
from rbcflow.driver.acceleration import TIME_SCALE_MARGIN
from rbcflow.driver.cost import estimate_run
from rbcflow.driver.duration import (
    BENDING_RELAXATION,
    LOADING_TIMES,
    SHEAR_TURNS,
    phase_durations,
    steps_adaptive,
    steps_fixed,
)
from rbcflow.solver.checks import derive

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PACKAGE_ROOT = Path(rbcflow.__file__).resolve().parents[1]


def _cost_model():
    """benchmarks/cost_model.py, the one reader of the committed studies' tables."""
    spec = importlib.util.spec_from_file_location(
        "cost_model", ROOT / "benchmarks" / "cost_model.py"
    )
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def _committed_points() -> list[tuple[str, object, int]]:
    """The earlier quick study's points (R = 5, fixed a) with their measured steps."""
    module = _cost_model()
    return module.committed_points(module.EARLIER)


def _estimate_over_measured(
    points: list[tuple[str, object, int]],
) -> tuple[list[float], dict[str, float]]:
    """Estimated / measured steps per point, and the points outside a factor 1.5."""
    ratios = [estimate_run(cfg).steps_expected / steps for _, cfg, steps in points]  # type: ignore[arg-type]  # fmt: skip
    outside = {
        n: round(r, 2)
        for (n, _, _), r in zip(points, ratios, strict=True)
        if not 1 / 1.5 <= r <= 1.5
    }
    return ratios, outside


def test_the_estimate_holds_on_the_earlier_quick_study() -> None:
    """66 of the 69 measured points within a factor 1.5. The three outside are the points
    issue 27 names as broken: the four-roll cell drifting off its saddle (10 1/s at mu_m =
    3.18e-7, a stalled relaxation: 0.52; 120 1/s at 6.4e-8: 0.65) and the degenerate shear at
    123 1/s (1.52)."""
    points = _committed_points()
    ratios, outside = _estimate_over_measured(points)
    print(f"estimate / measured: {min(ratios):.2f} to {max(ratios):.2f}")
    print("outside 1.5x:", outside)
    assert len(ratios) == 69
    assert set(outside) <= {
        "fourroll 10 mu_m=3.18e-07 kS=5.3e-06",
        "fourroll 120 mu_m=6.4e-08 kS=5.3e-06",
        "shear 123 mu_m=3.18e-07 kS=5.3e-06",
    }
    assert all(1 / 2 <= r <= 2 for r in ratios)


def test_the_estimate_holds_on_the_committed_study() -> None:
    """The committed R = 8 study (examples/paper-r8.toml, adaptive a, docs/results): 46 of its
    47 points within a factor 1.5 (0.69-1.44); outside, the four-roll mill at 8.33 1/s with
    mu_m = 1.59e-7 (0.66), whose loading outlasts the model's viscoelastic time."""
    points = _cost_model().committed_points()
    ratios, outside = _estimate_over_measured(points)
    print(f"estimate / measured: {min(ratios):.2f} to {max(ratios):.2f}; outside 1.5x: {outside}")
    assert len(ratios) == 47
    assert set(outside) <= {"fourroll 8.33 mu_m=1.59e-07 kS=5.3e-06"}
    assert all(1 / 2 <= r <= 2 for r in ratios)


def test_phase_durations_take_the_slowest_mode_within_the_limits() -> None:
    long = 'protocol.max_load_time="2 s"'
    shear = load_config(EXAMPLES / "shear.toml", ["cell.mu_m=0", "load.strength=1.23", long])
    d = phase_durations(shear, sigma_Pa=2 * 1.2e-3 * 1.23)
    # without membrane viscosity the flow's own time decides the loading: ~2 / gdot
    assert d.loading_s == pytest.approx(SHEAR_TURNS / 1.23)
    assert d.loading_s > LOADING_TIMES * d.tau_load_s
    assert d.relaxation_s == pytest.approx(max(d.decay_times * d.tau_s, d.bending_s))
    assert d.bending_s <= BENDING_RELAXATION * 0.3587  # t_b = mu_out r^3 / kB = 0.359 s
    short = load_config(
        EXAMPLES / "shear.toml",
        ["cell.mu_m=0", "load.strength=1.23", 'protocol.max_load_time="50 ms"'],
    )
    assert phase_durations(short, 2 * 1.2e-3 * 1.23).loading_s == 0.05
    # the membrane's viscosity adds mu_m / G to the response: 1.59e-7 / 5.3e-6 = 30 ms
    visc = load_config(EXAMPLES / "stretch.toml", [])
    dv = phase_durations(visc, 4.6)
    d0 = phase_durations(load_config(EXAMPLES / "stretch.toml", ["cell.mu_m=0"]), 4.6)
    assert dv.tau_s - d0.tau_s == pytest.approx(1.04 * 1.59e-7 / 5.3e-6, rel=1e-3)


def test_the_adaptive_replay_runs_at_the_cap_once_the_shape_is_slow() -> None:
    cfg = load_config(
        EXAMPLES / "stretch.toml", ["cell.mu_m=0", 'numerics.time_acceleration="auto"']
    )
    lim = derive(cfg).acceleration
    block, dt1 = 2e-4, lim.units1.time_unit
    cap = lim.choose(math.inf)
    long_steps, lo, hi = steps_adaptive(1.0, 1e-3, False, lim, block, 19)
    assert (lo, hi) == (lim.start, cap)
    # at most the whole phase at the cap plus the ramp; at least the phase at the cap
    at_cap = steps_fixed(1.0, block, math.ceil(block / (cap * dt1)), 19)
    assert at_cap <= long_steps < 1.1 * at_cap
    # a slowest mode of 2 ms caps a in the relaxation at the inertia bound at 2 ms, counted at
    # the controller's margin (half)
    _, _, hi_slow = steps_adaptive(1.0, 1e-3, False, lim, block, 19, t_slow_s=2e-3)
    assert hi_slow == lim.choose(TIME_SCALE_MARGIN * 2e-3) < cap


def test_an_adaptive_tiny_run_costs_what_its_estimate_says(tmp_path: Path) -> None:
    """Both phases run to their limits, so the count rests on the replay of the controller:
    the a it expects against the a the run took."""
    out = tmp_path / "run"
    sets = [
        "numerics.radius_lattice=5",
        "numerics.mesh_frequency=5",
        'numerics.time_acceleration="auto"',
        "cell.mu_m=0",
        'protocol.max_load_time="1.2 ms"',
        'protocol.max_relax_time="1.2 ms"',
        'protocol.sample_interval="6 us"',
    ]
    env = dict(os.environ, PYTHONPATH=os.fspath(PACKAGE_ROOT), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "rbcflow", "--threads", "1", "run", "--no-progress"]
    cmd += ["--out", os.fspath(out), *[a for s in sets for a in ("--set", s)]]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=240)
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    est = s["estimate"]
    ratio = est["steps_expected"] / s["steps"]
    print(f"steps {s['steps']}, estimated {est['steps_expected']} ({ratio:.2f}); a used "
          f"{s['time_acceleration']}, expected {est['acceleration_span']}")  # fmt: skip
    assert 1 / 1.5 <= ratio <= 1.5
    assert est["time_acceleration"] == "auto in [1, 1000]"
    assert s["time_acceleration"]["min"] >= 1 and s["time_acceleration"]["changes"] > 0
