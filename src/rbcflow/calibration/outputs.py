"""What a calibration writes: calibration.json, residuals.csv, calibration.png, summary.txt.

- ``calibration.json``: the estimate of each parameter (SI), its sd in log10 and its 95 %
  interval (None where it is not identifiable, with the combinations that are), the surrogate's
  own uncertainty at the estimate, the bootstrap's interval if asked for, the stopping rule's
  steps, the design, every parameter set simulated with its runs (name, path, status,
  core-hours), the total cost, the rbcflow version and the resolved experiment;
- ``residuals.csv``: per observation the data, its sd, the model at the estimate and the
  weighted residual;
- ``calibration.png``: rbcflow.calibration.figure;
- ``summary.txt``: the text `summary_text` gives, also printed by the command.

All written atomically (rbcflow.io.atomic).
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow._version import __version__
from rbcflow.calibration.estimate import Result
from rbcflow.calibration.experiment import Experiment
from rbcflow.calibration.figure import draw
from rbcflow.io.atomic import atomic_write_json, atomic_write_text

RESULT_FILE = "calibration.json"


def _runs(result: Result) -> list[dict[str, Any]]:
    return [{**r, "stage": e.stage, "params": e.params} for e in result.evaluations for r in e.runs]


def result_dict(exp: Experiment | None, result: Result) -> dict[str, Any]:
    fit, space = result.fit, result.space
    runs = _runs(result)
    return {
        "rbcflow_version": __version__,
        "experiment": None if exp is None else exp.to_dict(),
        "estimate": fit.params,
        "units": {p.key: p.unit for p in space.params},
        "intervals": fit.intervals.to_dict(),
        "surrogate_sd_log10": dict(zip(space.keys, fit.surrogate_sd.tolist(), strict=True)),
        "at_bound": fit.at_bound,
        "bootstrap": result.bootstrap,
        "weakest_direction_check": result.weakest,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "steps": [vars(s) for s in result.steps],
        "design": [space.from_unit(u) for u in result.design_u],
        "evaluations": [
            {"params": e.params, "stage": e.stage, "values": e.values, "core_h": e.core_h}
            for e in result.evaluations
        ],
        "runs": runs,
        "simulations": len(result.evaluations),
        "runs_count": len(runs),
        "core_h": float(sum(r.get("core_h") or 0.0 for r in runs)),
        "model_calls_this_session": result.model_calls,
    }


def residual_rows(result: Result) -> list[dict[str, Any]]:
    fit, data = result.fit, result.data
    w = 1.0 / data.sd if data.sd_given else np.ones(len(data.observations))
    rows = []
    for o, model, wi in zip(data.observations, fit.predicted, w, strict=True):
        rows.append(
            {
                "label": o.label,
                "quantity": o.quantity,
                "load": data.loads[o.run],
                "phase": o.phase,
                "time_s": o.time_s,
                "data": o.value,
                "sd": o.sd,
                "model": float(model),
                "weighted_residual": float((model - o.value) * wi),
            }
        )
    return rows


def _csv(rows: list[dict[str, Any]]) -> str:
    import csv

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(
            {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
        )
    return buf.getvalue()


def _line(key: str, unit: str, value: float, ints: Any, i: int, sur: float) -> str:
    if not ints.identifiable[i]:
        return f"  {key} = {value:.4g} {unit}: not identifiable from these data"
    sd = ints.sd_log10[i]
    return (
        f"  {key} = {value:.4g} {unit}, 95 % interval [{ints.lo95[i]:.4g}, "
        f"{ints.hi95[i]:.4g}] {unit} (sd {100 * (10**sd - 1):.2g} %; the surrogate's own "
        f"{100 * (10**sur - 1):.2g} %)"
    )


def summary_text(name: str, result: Result, total_core_h: float, runs: int) -> str:
    fit, space = result.fit, result.space
    ints = fit.intervals
    lines = [
        f"rbcflow calibrate {name}: {result.data.kind}, "
        f"{len(result.data.observations)} values, {space.dim} parameter(s)"
    ]
    for i, p in enumerate(space.params):
        lines.append(_line(p.key, p.unit, fit.params[p.key], ints, i, fit.surrogate_sd[i]))
    if ints.message:
        lines.append(f"  {ints.message}")
    if result.bootstrap:
        b = result.bootstrap
        lines.append(
            f"  bootstrap ({b['resamples']} resamples): "
            + ", ".join(f"{k} [{b['lo95'][k]:.4g}, {b['hi95'][k]:.4g}]" for k in space.keys)
        )
    if fit.at_bound:
        lines.append(f"  at its bound: {', '.join(fit.at_bound)}: widen the bounds")
    if not math.isnan(ints.chi2_dof):
        lines.append(f"  chi^2 per degree of freedom: {ints.chi2_dof:.3g}")
    elif not result.data.sd_given:
        lines.append(
            f"  no sd in the data: the scatter taken from the residuals, rms {ints.scale:.3g}"
        )
    lines.append(f"  {result.stop_reason}")
    lines.append(
        f"  {len(result.evaluations)} parameter sets simulated ({runs} runs, "
        f"{total_core_h:.3g} core-hours); {result.model_calls} new this session"
    )
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, exp: Experiment | None, result: Result) -> str:
    """Write the four outputs into ``out``; return the summary text."""
    d = result_dict(exp, result)
    atomic_write_json(out / RESULT_FILE, d)
    atomic_write_text(out / "residuals.csv", _csv(residual_rows(result)))
    design = np.array([e.values for e in result.evaluations if e.stage == "design"])
    name = exp.name if exp is not None else "calibration"
    draw(out / "calibration.png", result.data, result.fit.predicted, design, name)
    text = summary_text(name, result, d["core_h"], d["runs_count"])
    atomic_write_text(out / "summary.txt", text)
    return text
