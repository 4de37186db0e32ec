"""Synthetic experiments for the calibration's recovery checks (``rbcflow validate calibration``).

A `Case` is a measurement the solver itself makes at known parameters (`Case.truth`), at a finer
resolution than the calibration's runs, so that the grid error is part of what is recovered.
`make_experiment` runs it as a sweep (OUT/synthetic/, resumable), reads what an experiment would
record straight from the runs' own outputs, adds noise at the level of optical-tweezers data
(`NOISE`, seeded) and writes the data file and the experiment file the calibration then reads:

- ``static_stretch``: the steady loaded diameters (summary.json's ``caliper_um``) at each force,
  each plus a normal error of sd 0.5 um, compared as changes from rest (``diameters =
  "change"``, the rest diameters the synthetic run's own first sample, exact);
- ``times``: the run's fitted t_R (or t_L), times a normal factor of sd 10 %, its sd the 10 %
  of the value written;
- ``dynamics``: samples of timeseries.csv, loading rows from the switch-on and relaxation rows
  from the release (the first relaxation sample), the diameters with the 0.5 um error (as
  changes from rest, like the static curve's), or D
  with the error the diameters' 0.5 um give it, sd = 2 * 0.5 um * sqrt(a^2 + b^2) / (a + b)^2.

The base configuration (`BASE`) is the paper's stretching set-up (examples/stretch.toml): a 28 x
12 x 12 um box (28 x 14 x 14 um for --quick, whose R = 4 needs it), the load on 5 % of the
vertices at each end, with the adaptive time acceleration and no snapshots or checkpoints.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow.calibration.rest import model_rest
from rbcflow.io.atomic import atomic_write_text
from rbcflow.study.layout import config_toml, point_dir
from rbcflow.study.naming import point_name

NOISE = {"diameter_um": 0.5, "time_rel": 0.10}  # optical tweezers: diameters +-0.5 um, times 10 %
BASE: dict[str, Any] = {
    "setup": "stretch",
    "cell": {"kS": 5.3e-6, "mu_m": 1.59e-7},
    "load": {"strength": 35e-12, "fraction": 0.05},
    "box": {"size": [28e-6, 12e-6, 12e-6]},
    "numerics": {"time_acceleration": "auto"},
    "protocol": {"max_load_time": 0.5, "max_relax_time": 0.5, "sample_interval": 200e-6},
    "output": {"snapshot_interval": 0, "checkpoint_interval": 0},
}
STATIC_PROTOCOL = {"max_load_time": 0.06, "max_relax_time": 0.5e-3, "sample_interval": 20e-6}
# the grid of the synthetic data and of the calibration's runs (R = n): full and --quick
RESOLUTIONS = {False: (6, 5), True: (5, 4)}
# the box of both: at R = 4 the cell and the 4-point kernel need 13 um across (the paper's 12)
BOXES = {False: [28e-6, 12e-6, 12e-6], True: [28e-6, 14e-6, 14e-6]}
SAMPLES_PER_PHASE = 15  # dynamics: rows per phase taken from the synthetic run


@dataclass(frozen=True)
class Case:
    """One recovery check: the data a synthetic cell gives, what is estimated, within what."""

    name: str
    title: str
    kind: str  # static_stretch | times | dynamics
    forces_pN: tuple[float, ...]
    truth: dict[str, float]  # the estimated parameters' true values (SI)
    bounds: dict[str, tuple[float, float]]  # their bounds (SI)
    fixed: dict[str, float]  # held, at the truth's values
    quantity: str  # times: t_R; dynamics: D or diameters; static: diameters
    protocol: dict[str, float] = field(default_factory=dict)

    def config(self, resolution: int, quick: bool) -> dict[str, Any]:
        """The runs' configuration (TOML-shaped) at the truth, ``resolution`` and the box of
        the variant (`BOXES`)."""
        cfg = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
        cfg["box"]["size"] = list(BOXES[quick])
        cfg["protocol"].update(self.protocol)
        cfg["numerics"].update({"radius_lattice": resolution, "mesh_frequency": resolution})
        for key, value in {**self.fixed, **self.truth}.items():
            section, name = key.split(".", 1)
            cfg[section][name] = value
        return cfg


KS, MU = 6.4e-6, 2.1e-7  # the truths: off the designs' grid points
KS_BOUNDS, MU_BOUNDS = (3e-6, 1.2e-5), (5e-8, 5e-7)
CASES: dict[str, Case] = {
    c.name: c
    for c in (
        Case("stretch-kS", "kS from a static stretching curve (5 forces, 5-70 pN)",
             "static_stretch", (5, 20, 35, 50, 70), {"cell.kS": KS}, {"cell.kS": KS_BOUNDS},
             {"cell.mu_m": 0.0}, "diameters", STATIC_PROTOCOL),
        Case("tR-mu_m", "mu_m from a recovery time t_R (35 pN, kS known)", "times", (35,),
             {"cell.mu_m": MU}, {"cell.mu_m": MU_BOUNDS}, {"cell.kS": 5.3e-6}, "t_R"),
        Case("curve-mu_m", "mu_m from a loading/relaxation curve D(t) (70 pN, kS known)",
             "dynamics", (70,), {"cell.mu_m": MU}, {"cell.mu_m": MU_BOUNDS},
             {"cell.kS": 5.3e-6}, "D"),
        Case("curve-kS-mu_m", "kS and mu_m from the diameters' loading and relaxation (70 pN)",
             "dynamics", (70,), {"cell.kS": KS, "cell.mu_m": MU},
             {"cell.kS": KS_BOUNDS, "cell.mu_m": MU_BOUNDS}, {}, "diameters"),
    )
}  # fmt: skip


def noisy_diameters(a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Diameters (um) plus a normal error of sd NOISE["diameter_um"]."""
    return np.asarray(a, float) + rng.normal(0.0, NOISE["diameter_um"], np.shape(a))


def noisy_time(t: float, rng: np.random.Generator) -> tuple[float, float]:
    """A time times a normal factor of sd NOISE["time_rel"]; (value, its sd as written)."""
    value = float(t) * (1.0 + NOISE["time_rel"] * rng.normal())
    return value, NOISE["time_rel"] * value


def d_sd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sd of D = (a - b) / (a + b) from independent errors NOISE["diameter_um"] on a, b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return 2.0 * NOISE["diameter_um"] * np.sqrt(a**2 + b**2) / (a + b) ** 2


def _csv(header: list[str], rows: list[list[Any]], comment: str) -> str:
    buf = io.StringIO()
    buf.write("".join(f"# {line}\n" for line in comment.splitlines()))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows([[f"{v:.6g}" if isinstance(v, float) else v for v in r] for r in rows])
    return buf.getvalue()


def static_rows(summaries: list[dict], rng: np.random.Generator) -> tuple[list[str], list]:
    header = ["force_pN", "axial_um", "transverse_um", "axial_sd_um", "transverse_sd_um"]
    rows = []
    for s in summaries:
        cal = s["caliper_um"]
        a, b = noisy_diameters(np.array([cal["axial"], cal["transverse"]]), rng)
        sd = NOISE["diameter_um"]
        rows.append([float(s["load"]) * 1e12, float(a), float(b), sd, sd])
    return header, rows


def phase_samples(series: Any, n: int) -> list[tuple[str, float, Any]]:
    """``n`` rows per phase, evenly spread over its samples (the loading's first, D = 0, left
    out): (phase, time from the switch-on or the release, the row)."""
    out = []
    for phase in ("loading", "relaxation"):
        rows = series[series["phase"] == phase]
        t0 = float(rows["time_s"].iloc[0])
        idx = np.unique(np.linspace(1 if phase == "loading" else 0, len(rows) - 1, n).astype(int))
        out += [(phase, float(rows["time_s"].iloc[i]) - t0, rows.iloc[i]) for i in idx]
    return out


def dynamics_rows(series: Any, quantity: str, rng: np.random.Generator) -> tuple[list, list]:
    rows = []
    for phase, t, row in phase_samples(series, SAMPLES_PER_PHASE):
        a, b = float(row["caliper_axial_um"]), float(row["caliper_transverse_um"])
        if quantity == "D":
            sd = float(d_sd(a, b))
            rows.append([t, phase, float(row["D"]) + sd * rng.normal(), sd])
        else:
            na, nb = noisy_diameters(np.array([a, b]), rng)
            rows.append([t, phase, float(na), float(nb)])
    if quantity == "D":
        return ["time_s", "phase", "D", "D_sd"], rows
    return ["time_s", "phase", "axial_um", "transverse_um"], rows


def synthetic_sweep(case: Case, resolution: int, quick: bool) -> dict[str, Any]:
    """The sweep (a mapping for rbcflow.study.spec.load_sweep) of the synthetic runs."""
    cfg = case.config(resolution, quick)
    points = []
    for f in case.forces_pN:
        over = {"load.strength": f * 1e-12}
        points.append({**over, "name": point_name("stretch", over)})
    return {"name": f"synthetic-{case.name}", **cfg, "points": points}


def run_synthetic(case: Case, out: Path, quick: bool, options: Any) -> list[Path]:
    """Run (or resume) the synthetic cell's runs in ``out`` (the variant's finer grid); their
    run directories."""
    from rbcflow.study.coordinator import run_sweep
    from rbcflow.study.spec import load_sweep

    mapping = synthetic_sweep(case, RESOLUTIONS[quick][0], quick)
    run_sweep(load_sweep(mapping, out), out, options)
    return [point_dir(out, p["name"]) for p in mapping["points"]]


def data_table(case: Case, runs: list[Path], seed: int) -> tuple[dict[str, Any], str | None]:
    """The experiment file's [data] table and the CSV text (None for summary numbers)."""
    import pandas as pd

    from rbcflow.errors import ConfigError

    summaries = [json.loads((r / "summary.json").read_text(encoding="utf-8")) for r in runs]
    rng = np.random.default_rng(seed)
    what = f"synthetic: rbcflow at {case.truth} (noise seed {seed})"
    if case.kind == "times":
        t = summaries[0].get(case.quantity)
        if not isinstance(t, (int, float)) or not math.isfinite(t):
            raise ConfigError(f"{case.name}: {case.quantity}", t, "the synthetic run has no fit")
        value, sd = noisy_time(t, rng)
        return {"kind": "times", "load": case.forces_pN[0] * 1e-12,
                f"values.{case.quantity}": [value, sd]}, None  # fmt: skip
    if case.kind == "static_stretch":
        header, rows = static_rows(summaries, rng)
        return {"kind": case.kind, "file": "data.csv", **rest_table(runs[0])}, _csv(
            header, rows, what
        )
    series = pd.read_csv(runs[0] / "timeseries.csv")
    header, rows = dynamics_rows(series, case.quantity, rng)
    table: dict[str, Any] = {"kind": "dynamics", "file": "data.csv"}
    table["load"] = case.forces_pN[0] * 1e-12
    if case.quantity != "D":
        table["sd"] = f"{NOISE['diameter_um']} um"
        table.update(rest_table(runs[0]))
    return table, _csv(header, rows, what)


def rest_table(run: Path) -> dict[str, Any]:
    """[data]'s diameters = "change" with the synthetic cell's own rest diameters (its run's
    first sample, exact: every run of the synthetic cell starts from the same rest shape)."""
    rest = model_rest(run)
    return {
        "diameters": "change",
        "rest_axial_um": rest["axial_um"],
        "rest_transverse_um": rest["transverse_um"],
    }


def make_experiment(case: Case, out: Path, quick: bool, seed: int, options: Any) -> Path:
    """The synthetic runs (OUT/synthetic/), their data and the experiment file; its path."""
    runs = run_synthetic(case, out / "synthetic", quick, options)
    return write_experiment(case, out, quick, seed, runs)


def write_experiment(case: Case, out: Path, quick: bool, seed: int, runs: list[Path]) -> Path:
    """The noisy data of ``runs`` and OUT/experiment.toml: the calibration at the variant's
    coarser grid (`RESOLUTIONS`), from the bounds' geometric middle; its path."""
    table, text = data_table(case, runs, seed)
    if text is not None:
        atomic_write_text(out / "data.csv", text)
    base = case.config(RESOLUTIONS[quick][1], quick)
    for key in case.truth:  # the runs start from the bounds' geometric middle, not the truth
        section, name = key.split(".", 1)
        base[section][name] = math.sqrt(case.bounds[key][0] * case.bounds[key][1])
    atomic_write_text(out / "base.toml", config_toml(base))
    experiment = {
        "name": case.name,
        "base": "base.toml",
        "data": table,
        "estimate": {k: list(v) for k, v in case.bounds.items()},
        "fixed": dict(case.fixed),
        "method": {"levels": 3, "max_iterations": 6, "seed": seed},
    }
    path = out / "experiment.toml"
    atomic_write_text(path, config_toml(experiment))
    return path
