"""The results table of a sweep: DIR/results.csv and DIR/results.parquet, one row per point.

Columns: the point's name and status (done, running, interrupted, failed, pending), its quality
flag and the reasons for it (rbcflow.driver.quality: only "ok" points decide anything), the
summary.json keys of its run (null where a fit failed: NaN in the table), how its load was given
(strength or sigma, and the conversion), the run's bookkeeping (attempts, error, wall time, steps,
threads, host) and the resolution settings that tell a coarse point from a fine one. A point that
has not finished still has its configuration columns (setup, load, sigma_Pa, mu_m, kS, ...), taken
from the resolved sweep, so a report of a partial sweep can say what is missing. Both files are
written atomically (rbcflow.io.atomic).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rbcflow.config import load_unit
from rbcflow.driver.quality import instability, point_quality
from rbcflow.driver.summary import COLUMN_DTYPES, FIT_KEYS, table_values
from rbcflow.errors import ConfigError
from rbcflow.io.atomic import atomic_write_bytes, atomic_write_text
from rbcflow.study.layout import State, disk_status, point_dir

if TYPE_CHECKING:
    import pandas as pd

    from rbcflow.study.spec import Sweep

STATUSES = ("done", "running", "interrupted", "failed", "pending")
# The columns in table order: the point's identity and how its load was given, the summary.json
# results (their dtypes from rbcflow.driver.summary.FIELDS), its resolution settings and the
# sweep's bookkeeping. "boolean"/"Int64" are pandas' nullable dtypes.
_SWEEP_DTYPES = {
    "point": "string",
    "status": "string",
    "quality": "string",
    "quality_reason": "string",
    "load_given": "string",
    "sigma_given_Pa": "float64",
    "sigma_conversion": "string",
    "radius_lattice": "float64",
    "mesh_frequency": "Int64",
    "time_acceleration": "float64",
    "viscosity_ratio": "float64",
    "skalak_form": "string",
    "host": "string",
    "attempts": "Int64",
    "failures": "Int64",
    "error": "string",
    "path": "string",
}
_ORDER = (
    "point", "status", "quality", "quality_reason", "setup", "load", "load_unit", "sigma_Pa",
    "load_given", "sigma_given_Pa",
    "sigma_conversion", "mu_m", "kS", "D_av",
    *(c for k in FIT_KEYS for c in (k, f"{k}_err")),
    "loading_model", "loading_refit", "loading_fit_rms", "relaxation_fit_rms", "caliper_axial_um",
    "caliper_transverse_um",
    "loading_converged", "loading_reason", "loading_duration_s", "relaxation_converged",
    "relaxation_reason", "relaxation_duration_s", "shear_oscillation", "centroid_offset_um",
    "centring_corrections", "volume_change", "radius_lattice",
    "mesh_frequency", "time_acceleration", "acceleration_min", "acceleration_max",
    "acceleration_changes", "viscosity_ratio", "skalak_form", "steps",
    "wall_time_s", "threads", "host", "attempts", "failures", "error", "path",
)  # fmt: skip
COLUMNS: tuple[tuple[str, str], ...] = tuple(
    (c, {**COLUMN_DTYPES, **_SWEEP_DTYPES}[c]) for c in _ORDER
)
NAMES = tuple(c for c, _ in COLUMNS)


def point_row(
    point: Any, run_dir: Path, entry: Mapping[str, Any], status: str, root: Path
) -> dict[str, Any]:
    """One table row from a sweep point, its run directory and its sweep-state entry."""
    cfg = point.config
    row: dict[str, Any] = {
        "point": point.name,
        "status": status,
        "setup": cfg["setup"],
        "load": cfg["load"]["strength"],
        "load_unit": load_unit(cfg["setup"]),
        "sigma_Pa": point.sigma_Pa,
        "load_given": point.load_given,
        "sigma_given_Pa": point.sigma_given_Pa,
        "sigma_conversion": point.conversion or None,
        "mu_m": cfg["cell"]["mu_m"],
        "kS": cfg["cell"]["kS"],
        "radius_lattice": cfg["numerics"]["radius_lattice"],
        "mesh_frequency": cfg["numerics"]["mesh_frequency"],
        # the setting where it is a number; an adaptive a shows in acceleration_min / _max
        "time_acceleration": _fixed_acceleration(cfg["numerics"]["time_acceleration"]),
        "viscosity_ratio": cfg["fluid"]["viscosity_ratio"],
        "skalak_form": cfg["cell"]["skalak_form"],
        "wall_time_s": entry.get("wall_time_s"),
        "threads": entry.get("threads"),
        "host": entry.get("host"),
        "attempts": entry.get("attempts", 0),
        "failures": entry.get("failures", 0),
        "error": entry.get("error") if status != "done" else None,
        "path": os.path.relpath(run_dir, root),
    }
    summary_path = run_dir / "summary.json"
    if status == "done" and summary_path.is_file():
        s = json.loads(summary_path.read_text(encoding="utf-8"))
        row.update(table_values(s))
    row["quality"], row["quality_reason"] = row_quality(row)
    return row


def _fixed_acceleration(value: Any) -> float | None:
    return float(value) if isinstance(value, (int, float)) else None


def row_quality(row: Mapping[str, Any]) -> tuple[str | None, str | None]:
    """A point's quality flag and its reasons (rbcflow.driver.quality): a done point's from its
    run's values, a failed one's "unstable" where its error says so and "failed" otherwise; a
    point still to run has none."""
    status = row.get("status")
    if status == "done":
        return point_quality(row)
    if status == "failed":
        unstable = instability(row.get("error"))
        return ("unstable", unstable) if unstable else ("failed", row.get("error"))
    return None, None


def with_quality(df: pd.DataFrame) -> pd.DataFrame:
    """The table with the quality of every row that lacks one (a table written before the
    column existed is judged on the values it has)."""
    todo = df["quality"].isna()
    if todo.any():
        records = df[todo].astype(object).where(df[todo].notna(), None).to_dict("records")
        flags = [row_quality(r) for r in records]
        df.loc[todo, "quality"] = [f for f, _ in flags]
        df.loc[todo, "quality_reason"] = [r for _, r in flags]
    return df


def frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows to a DataFrame with every column of COLUMNS, in order, with its dtype."""
    import pandas as pd

    df = pd.DataFrame(rows, columns=list(NAMES))
    for name, dtype in COLUMNS:
        if dtype == "float64":
            df[name] = pd.to_numeric(df[name], errors="coerce").astype("float64")
        else:
            df[name] = df[name].astype(dtype)
    return df


def build_table(
    out: Path, sweep: Sweep, state: State, running: Collection[str] = ()
) -> pd.DataFrame:
    rows = []
    for p in sweep.points:
        path = point_dir(out, p.name)
        disk = disk_status(path)
        entry = state.points.get(p.name, {})
        if disk == "done":
            status = "done"
        elif p.name in running:
            status = "running"
        elif disk == "interrupted" and not entry.get("error"):
            status = "interrupted"
        elif disk in ("failed", "blocked") or entry.get("error"):
            status = "failed"
        else:
            status = disk if disk in STATUSES else "pending"
        rows.append(point_row(p, path, entry, status, out))
    return frame(rows)


def write_frame(df: pd.DataFrame, out: Path) -> None:
    """results.csv and results.parquet, each replaced atomically."""
    atomic_write_text(out / "results.csv", df.to_csv(index=False))
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    atomic_write_bytes(out / "results.parquet", buf.getvalue())


def write_table(
    out: Path, sweep: Sweep, state: State, running: Collection[str] = ()
) -> pd.DataFrame:
    df = build_table(out, sweep, state, running)
    write_frame(df, out)
    return df


def read_table(path: str | os.PathLike) -> pd.DataFrame:
    """The table of a sweep directory (or a results.csv/.parquet file), with COLUMNS' dtypes."""
    import pandas as pd

    p = Path(path)
    if p.is_dir():
        p = p / "results.parquet" if (p / "results.parquet").is_file() else p / "results.csv"
    if not p.is_file():
        raise ConfigError("DIR", os.fspath(path), "holds no results table (results.csv)")
    try:
        df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
    except Exception as exc:
        raise ConfigError("table", os.fspath(p), f"cannot be read ({exc})") from None
    missing = [c for c in ("point", "status", "setup") if c not in df.columns]
    if missing:
        raise ConfigError("table", os.fspath(p), f"is not an rbcflow results table: no {missing}")
    for c in NAMES:
        if c not in df.columns:
            df[c] = pd.NA
    return with_quality(frame(df[list(NAMES)].to_dict("records")))
