"""summary.json: what one run found, defined once for the run that writes it and the table.

`FIELDS` is the schema of the scalar results: each field's key in summary.json (dotted for a
nested one), the results-table column it fills, its dtype, unit and meaning. `build_summary`
writes a run's summary, `table_values` reads the columns back out of one (rbcflow.study.table
builds its rows with it), so the two cannot drift apart. Besides the scalars a summary carries
the fits themselves, the phases' outcomes, the lattice, the inertia report, the cost estimate,
the step timings, the version and the resolved configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rbcflow._version import __version__
from rbcflow.config import RunConfig
from rbcflow.driver.fitting import FitError, FitResult, fit_loading, fit_relaxation, fit_summary
from rbcflow.driver.protocol import Protocol, ProtocolState
from rbcflow.driver.quality import point_quality, time_problems


@dataclass(frozen=True)
class Field:
    """One scalar of summary.json and the results-table column it fills."""

    key: str  # summary.json key; "a.b" is summary["a"]["b"]
    column: str  # results-table column
    dtype: str  # pandas dtype of the column ("float64", "string", "boolean", "Int64")
    unit: str
    doc: str


FIT_KEYS = ("t_L", "t_R", "t_L_cos", "delta_L", "delta_R", "t_ratio")
_FIT_DOC = {
    "t_L": ("s", "loading time of the stretched-exponential fit"),
    "t_R": ("s", "relaxation time"),
    "t_L_cos": ("s", "shear: period scale of the loading oscillation (L2 fit)"),
    "delta_L": ("", "stretching exponent of the loading fit"),
    "delta_R": ("", "stretching exponent of the relaxation fit"),
    "t_ratio": ("", "t~ = t_L / t_R"),
}

FIELDS: tuple[Field, ...] = (
    Field("setup", "setup", "string", "", "the load: stretch, shear or fourroll"),
    Field("load", "load", "float64", "N or 1/s", "load.strength: force F or rate gdot"),
    Field("load_unit", "load_unit", "string", "", "the unit of load"),
    Field("sigma_Pa", "sigma_Pa", "float64", "Pa", "the load's characteristic stress"),
    Field("mu_m", "mu_m", "float64", "N s/m", "membrane viscosity"),
    Field("kS", "kS", "float64", "N/m", "elastic shear modulus"),
    Field("D_av", "D_av", "float64", "", "steady loaded deformation, D(0) of the relaxation"),
    *(
        Field(f"{k}{suffix}", f"{k}{suffix}", "float64", _FIT_DOC[k][0], doc)
        for k in FIT_KEYS
        for suffix, doc in (("", _FIT_DOC[k][1]), ("_err", "its standard error (fit)"))
    ),
    Field("caliper_um.axial", "caliper_axial_um", "float64", "um", "loaded length along load"),
    Field("caliper_um.transverse", "caliper_transverse_um", "float64", "um", "loaded width"),
    Field("loading.converged", "loading_converged", "boolean", "", "loading ended steady"),
    Field("loading.reason", "loading_reason", "string", "", "what ended the loading"),
    Field("relaxation.converged", "relaxation_converged", "boolean", "", "relaxation decayed"),
    Field("relaxation.reason", "relaxation_reason", "string", "", "what ended the relaxation"),
    Field("loading.duration_s", "loading_duration_s", "float64", "s", "the loading's length"),
    Field("relaxation.duration_s", "relaxation_duration_s", "float64", "s", "the relaxation's"),
    Field("fits.loading.model", "loading_model", "string", "", "L1 or L2 (shear)"),
    Field("fits.loading_refit", "loading_refit", "string", "", "why L2 was refitted with L1"),
    Field("shear_oscillation", "shear_oscillation", "float64", "", "shear: steady D's swing"),
    Field(
        "centroid_offset_um.max",
        "centroid_offset_um",
        "float64",
        "um",
        "largest offset of the centroid from the load's reference point (the box's centre)",
    ),
    Field(
        "fits.loading.rms_residual",
        "loading_fit_rms",
        "float64",
        "",
        "rms of the loading fit's residuals in units of D_av",
    ),
    Field(
        "fits.relaxation.rms_residual",
        "relaxation_fit_rms",
        "float64",
        "",
        "rms of the relaxation fit's residuals in units of D_av",
    ),
    Field(
        "centring.corrections",
        "centring_corrections",
        "Int64",
        "",
        "times the centring moved the cell back (load.centring)",
    ),
    Field("volume_change.max", "volume_change", "float64", "", "largest |V / V(0) - 1|"),
    Field("time_acceleration.min", "acceleration_min", "float64", "", "smallest a of the run"),
    Field("time_acceleration.max", "acceleration_max", "float64", "", "largest a of the run"),
    Field(
        "time_acceleration.changes",
        "acceleration_changes",
        "Int64",
        "",
        "times an adaptive a changed (numerics.time_acceleration)",
    ),
    Field("steps", "steps", "Int64", "", "lattice steps of the run"),
    Field("wall_time_s", "wall_time_s", "float64", "s", "wall time of all its sessions"),
    Field("threads", "threads", "Int64", "", "OpenMP threads"),
)
COLUMN_DTYPES = {f.column: f.dtype for f in FIELDS}


def _get(summary: dict[str, Any], key: str) -> Any:
    value: Any = summary
    for part in key.split("."):
        if not isinstance(value, dict):
            return None
        value = value.get(part)
    return value


def table_values(summary: dict[str, Any]) -> dict[str, Any]:
    """The results-table columns of one run's summary.json (None where it has no value)."""
    return {f.column: _get(summary, f.key) for f in FIELDS}


# Multiples of the fitted time at which the criteria end a phase of the fitted shape: the steady
# test at about 7 loading times (docs/protocol.md), the threshold test at ln(1/threshold)
# relaxation times, each with the stretched exponent, and a quarter more to spare.
LOADING_END_MULTIPLE = 7.4
LIMIT_MARGIN = 1.25
STEP_PARTS = ("fluid_s", "membrane_s", "spread_s", "interpolate_s", "classify_s")


@dataclass
class PhaseFits:
    """The fits of one run's two phases, with the data they were made on (for the plot)."""

    loading: FitResult | None
    relaxation: FitResult | None
    errors: list[str]
    t_load: np.ndarray
    y_load: np.ndarray  # D / D_av
    t_relax: np.ndarray  # from the release
    y_relax: np.ndarray
    loading_refit: str | None = None  # why the shear loading was refitted with L1


def fit_phases(cfg: RunConfig, state: ProtocolState, columns: Any) -> PhaseFits:
    """Fit the loading (L1, or L2 for shear) and the relaxation of D(t) / D_av.

    ``columns(name, phase)`` gives a time-series column of one phase. A fit that fails is None
    and its reason is in ``errors``; a phase stopped by its time limit keeps its fit (the
    summary flags it by ``converged = false``)."""
    d_av = float(state.D_av)
    t_load, d_load = columns("time_s", "loading"), columns("D", "loading")
    t_rel = columns("time_s", "relaxation") - state.release_time_s
    d_rel = columns("D", "relaxation")
    model = "L2" if cfg.setup == "shear" else "L1"
    errors: list[str] = []
    fit_L = fit_R = None
    refit = None
    try:
        fit_L = fit_loading(t_load, d_load / d_av, model)
    except FitError as exc:
        errors.append(str(exc))
    if fit_L is not None and model == "L2":
        problems = l2_problems(fit_L, float(t_load[-1] - t_load[0]) if len(t_load) else 0.0)
        if problems:
            try:
                fit_L = fit_loading(t_load, d_load / d_av, "L1")
                refit = f"L2 degenerate ({problems}): refitted with L1"
            except FitError as exc:
                errors.append(f"L2 degenerate ({problems}); the L1 refit failed: {exc}")
    try:
        fit_R = fit_relaxation(t_rel, d_rel / d_av)
    except FitError as exc:
        errors.append(str(exc))
    return PhaseFits(fit_L, fit_R, errors, t_load, d_load / d_av, t_rel, d_rel / d_av, refit)


def l2_problems(fit: FitResult, window_s: float) -> str:
    """Why an L2 loading fit is degenerate ("" where it is not): its oscillation time t_L^cos
    beyond the loading window (the cosine's first zero, at pi/2 t_L^cos, is then not in the data)
    or an uncertainty of t_L^cos at least its value, judged as the quality flag judges any
    fitted time (rbcflow.driver.quality.time_problems). Such a fit measures the damping, not the
    oscillation, and its t_L with it; L1 is the model the data can determine."""
    if fit.values.get("t_L_cos") is None:
        return ""
    problems = time_problems(
        "t_L_cos", fit.values["t_L_cos"], fit.errors.get("t_L_cos"), window_s, "loading"
    )
    return "; ".join(problems)


def acceleration_used(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """The time acceleration the run stepped at: smallest, largest, and how often it changed
    (every change holds from the next block on, so the next sample shows it)."""
    a = [float(r["time_acceleration"]) for r in samples if r.get("time_acceleration") is not None]
    changes = sum(x != y for x, y in zip(a, a[1:], strict=False))
    return {"min": min(a) if a else None, "max": max(a) if a else None, "changes": changes}


def build_summary(
    cfg: RunConfig,
    sim: Any,
    protocol: Protocol,
    fits: PhaseFits,
    wall_s: float,
    threads: int,
    estimate: dict[str, Any],
) -> dict[str, Any]:
    """summary.json of a finished run (``sim`` a rbcflow.solver.simulation.Simulation)."""
    st = protocol.state
    loaded = [r for r in st.samples if r["phase"] == "loading"][-1]
    summary = {
        "setup": cfg.setup,
        "load": cfg.load.strength,
        "load_unit": cfg.load.unit,
        "sigma_Pa": sim.sigma(),
        "mu_m": cfg.cell.mu_m,
        "kS": cfg.cell.kS,
        "D_av": float(st.D_av),
        **fit_summary(fits.loading, fits.relaxation),
        "caliper_um": {
            "axial": loaded["caliper_axial_um"],
            "transverse": loaded["caliper_transverse_um"],
        },
        "loading": vars(st.loading),
        "relaxation": vars(st.relaxation),
        "d_rest": protocol.d_rest,
        "limits_to_raise": limit_hints(cfg, st, fits.loading, fits.relaxation),
        "shear_oscillation": st.oscillation if cfg.setup == "shear" else None,
        "fits": {
            "loading": None if fits.loading is None else fits.loading.to_dict(),
            "relaxation": None if fits.relaxation is None else fits.relaxation.to_dict(),
            "errors": fits.errors,
            "loading_refit": fits.loading_refit,
        },
        **drift_and_volume(st.samples, sim.reference_point_um()),
        "centring": {"on": bool(sim.centring), **st.centring},
        "time_acceleration": acceleration_used(st.samples),
        "steps": sim.steps,
        "wall_time_s": wall_s,
        "threads": threads,
        "step_timings": step_timings(sim.solver.timings()),
        "lattice": sim.lattice.to_dict(),
        "inertia": sim.inertia.to_dict(),
        "estimate": estimate,
        "rbcflow_version": __version__,
        "config": cfg.to_dict(),
    }
    flag, reasons = point_quality(table_values(summary))
    summary["quality"] = {"flag": flag, "reasons": reasons}
    return summary


def drift_and_volume(samples: list[dict[str, Any]], reference_um: Any = None) -> dict[str, Any]:
    """The centroid's offset from the load's reference point (``reference_um``; by default the
    centroid at t = 0, where the set-up puts the cell: the box's centre, which is the four-roll
    mill's stagnation point and the shear's plane of zero velocity) and the relative change of
    the enclosed volume, each the largest over the run and at the release. With the centring on,
    a sample's offset is the one it had before the correction that followed it."""
    if not samples:
        return {"centroid_offset_um": None, "volume_change": None}
    keys = ("centroid_x_um", "centroid_y_um", "centroid_z_um")
    c = np.array([[r[k] for k in keys] for r in samples], dtype=float)
    v = np.array([r["volume_um3"] for r in samples], dtype=float)
    ref = c[0] if reference_um is None else np.asarray(reference_um, dtype=float)
    offset = np.linalg.norm(c - ref, axis=1)
    change = np.abs(v / v[0] - 1.0)
    loading = [i for i, r in enumerate(samples) if r["phase"] == "loading"]
    at = loading[-1] if loading else len(samples) - 1
    return {
        "centroid_offset_um": {"max": float(offset.max()), "at_release": float(offset[at])},
        "volume_change": {"max": float(change.max()), "at_release": float(change[at])},
    }


def step_timings(t: dict[str, Any]) -> dict[str, Any]:
    """Where this session's time loop went, by the solver's own clocks (since the run, or its
    last resume, started): seconds in each part of the coupled step and in whole steps, the
    steps they cover, how many of those overlapped the membrane and the spreading with the
    fluid, the mean step and the non-fluid share of the steps' time. In an overlapped step
    fluid_s counts the whole overlapped phase, and membrane_s, spread_s the time thread 0
    spent on them inside it (docs/performance.md), so there the parts sum to more than the
    step and non_fluid_fraction leaves those steps' membrane and spreading out."""
    out: dict[str, Any] = {p: float(t[p]) for p in STEP_PARTS}
    steps = int(t["steps"])
    out["step_s"] = float(t["step_s"])
    out["steps"] = steps
    out["overlapped_steps"] = int(t["overlapped_steps"])
    out["step_ms"] = 1e3 * out["step_s"] / steps if steps else None
    out["non_fluid_fraction"] = 1.0 - out["fluid_s"] / out["step_s"] if out["step_s"] > 0 else None
    return out


def limit_hints(
    cfg: RunConfig, st: ProtocolState, fit_L: FitResult | None, fit_R: FitResult | None
) -> list[str]:
    """One line per phase stopped by its time limit: which limit to raise, and to about what."""
    hints = []
    p = cfg.protocol
    phases = (
        ("loading", st.loading, fit_L, "t_L", "delta_L", LOADING_END_MULTIPLE, p.max_load_time),
        (
            "relaxation",
            st.relaxation,
            fit_R,
            "t_R",
            "delta_R",
            math.log(1.0 / p.relax_threshold),
            p.max_relax_time,
        ),
    )
    for phase, result, fit, t_key, d_key, multiple, limit in phases:
        if result is None or result.converged:
            continue
        key = "protocol.max_load_time" if phase == "loading" else "protocol.max_relax_time"
        wanted = 2.0 * limit
        how = "no fit to go by: doubled"
        if fit is not None and fit.values.get(t_key, 0) > 0 and fit.values.get(d_key, 0) > 0:
            t_fit, delta = fit.values[t_key], fit.values[d_key]
            wanted = max(LIMIT_MARGIN * t_fit * multiple ** (1.0 / delta), 1.2 * limit)
            how = f"from the fit, {t_key} = {t_fit:.3g} s, {d_key} = {delta:.3g}"
        hints.append(
            f"the {phase} stopped at {key} = {limit:.3g} s before it had "
            f"{'become steady' if phase == 'loading' else 'decayed'}; its fit is reported but "
            f"flagged not converged: raise {key} to about {wanted:.2g} s ({how})"
        )
    return hints
