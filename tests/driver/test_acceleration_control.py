"""The adaptive time acceleration's choice (rbcflow.driver.acceleration) on known D(t) curves,
and an adaptive run against a run at a small fixed a (rbcflow.driver.protocol)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rbcflow.config import load_config
from rbcflow.driver.acceleration import MEASURE_SAMPLES, TIME_SCALE_MARGIN, AccelerationControl
from rbcflow.solver.acceleration import grid_above
from rbcflow.solver.checks import derive

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _control(*settings: str) -> AccelerationControl:
    cfg = load_config(EXAMPLES / "stretch.toml", ["cell.mu_m=0", *settings])
    return AccelerationControl(derive(cfg).acceleration)


def test_before_enough_samples_a_stays_at_the_switch_value() -> None:
    ctl = _control('numerics.time_acceleration="auto"')
    t = np.arange(MEASURE_SAMPLES - 1) * 1e-4
    assert ctl.time_scale(t, 0.1 * t, 0 * t, 0.0, True) is None
    assert ctl.next(3.0, None, True) == ctl.at_switch(True) == ctl.limits.start


def test_the_measured_time_scale_of_an_exponential_decay_is_its_time_constant() -> None:
    ctl = _control('numerics.time_acceleration="auto"')
    tau = 4e-3
    t = np.linspace(0, 2e-3, 40)
    d = 0.2 * np.exp(-t / tau)
    measured = ctl.time_scale(t, d, 0 * t, 0.0, False)
    # the least-squares slope over the last 5 samples of an exponential, against their mean:
    # tau to second order in the window (2e-4 s here against tau = 4e-3 s), counted at half
    assert measured == pytest.approx(TIME_SCALE_MARGIN * tau, rel=1e-3)
    # a turning shape counts: a cell turning at 50 rad/s with D = 0.2 changes on 1/(2 * 50) s
    phi = 50.0 * t
    turning = ctl.time_scale(t, 0.2 + 0 * t, phi, 0.0, False)
    assert turning == pytest.approx(TIME_SCALE_MARGIN / 100, rel=1e-6)
    # while a flow is on, its 1/gdot bounds the time scale
    shear = AccelerationControl(
        derive(
            load_config(
                EXAMPLES / "shear.toml",
                ["cell.mu_m=0", "load.strength=10", 'numerics.time_acceleration="auto"'],
            )
        ).acceleration
    )
    assert shear.time_scale(t, 0.2 + 0 * t, 0 * t, 0.0, True) == pytest.approx(0.1)
    assert shear.time_scale(t, 0.2 + 0 * t, 0 * t, 0.0, False) == math.inf


def test_a_grows_one_grid_step_a_sample_and_drops_at_once() -> None:
    ctl = _control('numerics.time_acceleration="auto"')
    lim = ctl.limits
    a = 5.0
    seen = [a]
    for _ in range(30):  # a very slow state: every bound but the stiffness is far away
        a = ctl.next(a, 10.0, True)
        seen.append(a)
    assert seen[1] == grid_above(5.0) == 6.0
    assert all(b in (grid_above(x), x) for x, b in zip(seen, seen[1:], strict=False))
    assert seen[-1] == lim.choose(10.0) <= lim.a_stiffness
    # a fast change: a falls to what the bound allows at once
    fast = ctl.next(seen[-1], 1e-4, True)
    assert fast == lim.choose(1e-4) < 2.0


def test_a_range_clamps_the_choice() -> None:
    ctl = _control("numerics.time_acceleration=[3, 20]")
    assert ctl.next(20.0, 10.0, True) == 20.0
    assert ctl.next(20.0, 1e-6, True) == 3.0


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "timeseries.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_adaptive_run_matches_a_small_fixed_a(tmp_path: Path) -> None:
    """The embedded default at R = 5 (stretching, 35 pN, mu_m = 0): "auto" against a = 2, both
    loaded to steady and relaxed to 3 %. D(t) of the adaptive run (interpolated onto the fixed
    run's samples) within 0.5 % of D_av, t_L, t_R and D_av within 1 %, in fewer steps."""
    import rbcflow

    common = [
        "numerics.radius_lattice=5",
        "numerics.mesh_frequency=5",
        'protocol.sample_interval="40 us"',
    ]
    runs = {}
    for name, a in (("fixed", "2"), ("auto", '"auto"')):
        rbcflow.run(None, tmp_path / name, set=[*common, f"numerics.time_acceleration={a}"])
        runs[name] = tmp_path / name
    s = {k: json.loads((p / "summary.json").read_text()) for k, p in runs.items()}
    for key in ("D_av", "t_L", "t_R"):
        rel = s["auto"][key] / s["fixed"][key] - 1
        print(f"{key}: fixed {s['fixed'][key]:.5g}, auto {s['auto'][key]:.5g} ({100 * rel:+.2f} %)")
        assert abs(rel) < 0.01, key
    worst = 0.0
    for phase in ("loading", "relaxation"):
        rf = [r for r in _rows(runs["fixed"]) if r["phase"] == phase]
        ra = [r for r in _rows(runs["auto"]) if r["phase"] == phase]
        tf = np.array([float(r["time_s"]) for r in rf])
        ta = np.array([float(r["time_s"]) for r in ra])
        df = np.array([float(r["D"]) for r in rf])
        da = np.array([float(r["D"]) for r in ra])
        tf, ta = tf - tf[0], ta - ta[0]
        inside = ta <= tf[-1]
        worst = max(worst, float(np.abs(np.interp(ta[inside], tf, df) - da[inside]).max()))
    a_used = sorted({float(r["time_acceleration"]) for r in _rows(runs["auto"])})
    print(
        f"max |D_auto - D_fixed| = {100 * worst / s['fixed']['D_av']:.3f} % of D_av; steps "
        f"{s['fixed']['steps']} (a = 2) vs {s['auto']['steps']} (auto, a {a_used[0]:g}-"
        f"{a_used[-1]:g})"
    )
    assert worst < 0.005 * s["fixed"]["D_av"]
    assert s["auto"]["steps"] < s["fixed"]["steps"] / 5
