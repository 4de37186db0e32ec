"""The grid error of an estimate: the whole estimate repeated at a second resolution.

``[method] grid_check = N`` repeats the calibration with ``numerics.radius_lattice`` and
``numerics.mesh_frequency`` both N, in ``OUT/grid-check/`` (an ordinary calibration directory,
resumable like OUT), after the estimate at the experiment's own resolution. Each parameter's
grid error is the relative change of its estimate, ``estimate(N) / estimate - 1``: the data's
interval says nothing about the grid (docs/validation.md, "Calibration by recovery"), so this
is reported beside it, in calibration.json (``grid_check``) and summary.txt.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rbcflow.calibration.estimate import Result
    from rbcflow.calibration.experiment import Experiment

GRID_DIR = "grid-check"


def grid_experiment(exp: Experiment) -> Experiment:
    """``exp`` at the grid check's resolution, itself without a grid check."""
    from rbcflow.calibration.experiment import grid_config, start_config

    n = exp.method.grid_check
    config = grid_config(exp.config, n)
    cfg = start_config(config, exp.space, exp.data.loads[0], exp.source)
    return replace(
        exp,
        name=f"{exp.name}-grid{n}",
        config=config,
        method=replace(exp.method, grid_check=0),
        resolved=cfg.to_dict(),
    )


def grid_errors(result: Result, check: Result, n: int, out: Path) -> dict[str, Any]:
    """The grid check's record: its resolution, estimate, and each parameter's relative
    change (the grid error of the estimate at the experiment's resolution)."""
    keys = result.space.keys
    return {
        "resolution": n,
        "directory": os.fspath(out),
        "estimate": {k: check.fit.params[k] for k in keys},
        "relative_change": {k: check.fit.params[k] / result.fit.params[k] - 1.0 for k in keys},
    }


def summary_lines(record: dict[str, Any]) -> str:
    """The grid check's lines of summary.txt."""
    n = record["resolution"]
    parts = [
        f"{k} {record['estimate'][k]:.4g} ({100 * record['relative_change'][k]:+.2f} %)"
        for k in record["estimate"]
    ]
    return f"  grid check at R = n = {n} ({GRID_DIR}/): " + ", ".join(parts) + "\n"


def add_to_outputs(out: Path, record: dict[str, Any], text: str) -> str:
    """calibration.json with ``grid_check`` and summary.txt with its line; the new text."""
    from rbcflow.io.atomic import atomic_write_json, atomic_write_text

    path = out / "calibration.json"
    d = json.loads(path.read_text(encoding="utf-8"))
    d["grid_check"] = record
    atomic_write_json(path, d)
    text = text + summary_lines(record)
    atomic_write_text(out / "summary.txt", text)
    return text
