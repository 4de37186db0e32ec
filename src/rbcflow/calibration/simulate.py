"""The real model of a calibration: parameter sets as points of sweeps, observables read back.

`SweepModel.batch` turns parameter sets into one sweep (rbcflow.study.spec): one point per
parameter set and load of the data (a stretching curve: one run per force), from the
experiment's run configuration with the parameters set. Each batch is the sweep directory
``OUT/runs/<stage>/`` (``design``, ``refine-01``, ..., ``check``), run by the study's coordinator
on its executors (a local pool or Dask), so a rerun resumes it: finished points are not run
again. Every run is an ordinary run directory, ``OUT/runs/<stage>/points/<point>/``.

The observables come from each run's own outputs, so that they mean what they mean in a run:
the steady loaded diameters are summary.json's ``caliper_um`` (the last loading sample of a
loading that became steady, or lasted at least five of its fitted t_L), t_L, t_R and D_av are
the run's fits (docs/fitting.md), and D(t) or the diameters against time are its
timeseries.csv, interpolated at the data's times (loading from the switch-on, relaxation from
the release; past a phase's end its last value). A run that failed, or whose loading did not
become steady where steady values are compared, gives NaN, and its parameter set is left out
of the surrogate.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.calibration.data import Dataset
from rbcflow.calibration.experiment import Experiment
from rbcflow.calibration.rest import model_rest
from rbcflow.calibration.store import Evaluation
from rbcflow.study.layout import disk_status, point_dir
from rbcflow.study.naming import point_name

CALIPER = {"axial_um": "caliper_axial_um", "transverse_um": "caliper_transverse_um"}


def sweep_mapping(exp: Experiment, sets: list[dict[str, float]], stage: str) -> dict[str, Any]:
    """The sweep (a mapping for rbcflow.study.spec.load_sweep) of ``sets`` x the data's loads."""
    points = []
    for params in sets:
        for load in exp.data.loads:
            over: dict[str, Any] = {**params, "load.strength": load}
            points.append({**over, "name": point_name(exp.setup, over)})
    sections = {k: v for k, v in exp.config.items()}
    return {"name": f"{exp.name}-{stage}", **sections, "points": points}


def build_sweep(exp: Experiment, sets: list[dict[str, float]], stage: str) -> Any:
    """The resolved, validated sweep: every point through the run's own checks."""
    from rbcflow.study.spec import load_sweep

    return load_sweep(sweep_mapping(exp, sets, stage), exp.root)


def _summary(run: Path) -> dict[str, Any] | None:
    try:
        return json.loads((run / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.nan


STEADY_LOADING_TIMES = 5.0  # a loading this many fitted t_L long is within 1 % of its end


def loaded_steady(summary: dict[str, Any]) -> bool:
    """Whether a run's last loading sample is its steady state: the loading ended steady, or it
    ran at least 5 of its own fitted loading times t_L (1 - exp(-5) > 99 % of the way for an
    exponent delta_L = 1) - the steady test can miss a small D's noisy slope."""
    loading = summary.get("loading") or {}
    if loading.get("converged"):
        return True
    t_l, length = summary.get("t_L"), loading.get("duration_s")
    return bool(t_l and length and length >= STEADY_LOADING_TIMES * float(t_l))


def _series(run: Path) -> Any:
    import pandas as pd

    return pd.read_csv(run / "timeseries.csv")


def observe(data: Dataset, runs: list[Path]) -> list[float]:
    """The model's value of each observation from the runs (one per load of the data)."""
    summaries = [_summary(r) for r in runs]
    series: dict[int, Any] = {}
    rests = [model_rest(r) for r in runs] if data.change else []
    out = []
    for o in data.observations:
        s = summaries[o.run]
        if s is None:
            out.append(math.nan)
            continue
        if data.change:  # diameters as changes from the run's own rest (docs/calibration.md)
            out.append(_value(data, o, s, runs, series) - rests[o.run][o.quantity])
        else:
            out.append(_value(data, o, s, runs, series))
    return out


def _value(data: Dataset, o: Any, s: dict[str, Any], runs: list[Path], series: dict) -> float:
    """The model's value of one observation (absolute)."""
    if data.kind == "static_stretch":
        steady = loaded_steady(s)
        axis = o.quantity.removesuffix("_um")
        return _number((s.get("caliper_um") or {}).get(axis)) if steady else math.nan
    if data.kind == "times":
        return _number(s.get(o.quantity))
    if o.run not in series:
        series[o.run] = _series(runs[o.run])
    return _at_time(series[o.run], s, o.quantity, o.phase, o.time_s)


def _at_time(ts: Any, summary: dict[str, Any], quantity: str, phase: str, t: float) -> float:
    rows = ts[ts["phase"] == phase]
    if rows.empty:
        return math.nan
    time = rows["time_s"].to_numpy(float)
    if phase == "relaxation":
        time = time - float((summary.get("loading") or {}).get("duration_s") or time[0])
    column = CALIPER.get(quantity, quantity)
    return float(np.interp(t, time, rows[column].to_numpy(float)))


def run_info(out: Path, run: Path) -> dict[str, Any]:
    """A run's name, place, status, cost (core-hours from its summary) and quality flag."""
    s = _summary(run) or {}
    wall, threads = s.get("wall_time_s"), s.get("threads")
    core_h = float(wall) * int(threads) / 3600.0 if wall is not None and threads else None
    return {
        "name": run.name,
        "path": str(run.relative_to(out)),
        "status": disk_status(run),
        "core_h": core_h,
        "loading_converged": (s.get("loading") or {}).get("converged"),
        "quality": (s.get("quality") or {}).get("flag"),
    }


class SweepModel:
    """The simulation as the estimate's model: ``batch(sets, stage)`` runs a sweep."""

    def __init__(self, exp: Experiment, out: Path, options: Any, echo: Callable[[str], None]):
        self.exp, self.out, self.options, self.echo = exp, Path(out), options, echo

    def batch(self, sets: list[dict[str, float]], stage: str) -> list[Evaluation]:
        from rbcflow.study.coordinator import run_sweep

        sweep = build_sweep(self.exp, sets, stage)
        where = self.out / "runs" / stage
        self.echo(
            f"rbcflow calibrate: {stage}: {len(sets)} parameter set(s), "
            f"{len(sweep.points)} run(s) in {where}"
        )
        run_sweep(sweep, where, self.options)
        n = len(self.exp.data.loads)
        evaluations = []
        for params in sets:
            names = [p["name"] for p in sweep_mapping(self.exp, [params], stage)["points"]]
            runs = [point_dir(where, name) for name in names]
            assert len(runs) == n
            evaluations.append(
                Evaluation(
                    dict(params),
                    observe(self.exp.data, runs),
                    stage,
                    [run_info(self.out, r) for r in runs],
                )
            )
        return evaluations
