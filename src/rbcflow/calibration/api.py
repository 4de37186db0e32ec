"""``rbcflow.calibrate`` and ``rbcflow calibrate``: an experiment file in, an estimate out.

`calibrate` reads and checks the experiment file (rbcflow.calibration.experiment), prepares
OUT (a rerun with the same experiment resumes; another experiment is refused), runs the estimate
(rbcflow.calibration.estimate) with the simulations as its model (rbcflow.calibration.simulate)
and writes the outputs (rbcflow.calibration.outputs). `run_calibration` is the same on an
already built Experiment with any model: what a recovery check (a synthetic experiment at known
parameters) calls. `design_plan` is the dry run: the design's runs and their estimated cost.

This module imports nothing heavy at its top: ``import rbcflow`` stays fast.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

    from rbcflow.calibration.estimate import Result
    from rbcflow.calibration.experiment import Experiment

IDENTITY_FILE = "experiment.json"


def _identity(exp: Experiment) -> dict[str, Any]:
    d = exp.to_dict()
    return {k: d[k] for k in ("setup", "config", "estimate", "method", "resolved_config")} | {
        "data": [
            (o["quantity"], o["run"], o["value"], o["sd"], o["time_s"], o["phase"])
            for o in d["data"]["observations"]
        ]
        + [("loads", *exp.data.loads)]
    }


def prepare_out(out: Path, exp: Experiment) -> None:
    """Create OUT, or check that it holds this same experiment's calibration (resume)."""
    from rbcflow.errors import ConfigError, OutputError
    from rbcflow.io.atomic import atomic_write_json, json_default

    if out.exists() and not out.is_dir():
        raise ConfigError("--out", os.fspath(out), "exists and is not a directory")
    ident = json.loads(json.dumps(_identity(exp), default=json_default))
    path = out / IDENTITY_FILE
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(
                "--out", os.fspath(out), f"unreadable {IDENTITY_FILE} ({exc})"
            ) from None
        if old != ident:
            changed = [k for k in ident if old.get(k) != ident[k]]
            raise ConfigError(
                "--out",
                os.fspath(out),
                f"holds the calibration of another "
                f"experiment (its {', '.join(changed)} differ): use a new --out",
            )
        return
    if out.is_dir() and any(out.iterdir()):
        raise ConfigError("--out", os.fspath(out), "is not empty and holds no calibration")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError.from_os("--out", out, exc) from None
    atomic_write_json(path, ident)


def run_calibration(
    exp: Experiment,
    out: str | os.PathLike,
    model: Any = None,
    options: Any = None,
    echo: Callable[[str], None] = print,
    grid_model: Any = None,
) -> tuple[Result, str]:
    """The estimate for ``exp`` in ``out`` with ``model`` (default: the simulations, run as
    sweeps with ``options``, a rbcflow.study.coordinator.SweepOptions); the result and the
    summary text. The outputs are written into ``out``. With ``[method] grid_check`` the
    estimate is repeated at that resolution in ``out/grid-check/`` (rbcflow.calibration.
    gridcheck) with ``grid_model`` (default: the simulations, or ``model`` where given)."""
    from rbcflow.calibration.estimate import run_estimate
    from rbcflow.calibration.outputs import write_outputs
    from rbcflow.calibration.simulate import SweepModel
    from rbcflow.calibration.store import Store
    from rbcflow.study.coordinator import SweepOptions

    path = Path(out).resolve()
    if model is None:
        design_plan(exp)  # every run of the design through the run's own checks, first
    prepare_out(path, exp)
    given = model
    if model is None:
        opts = options or SweepOptions(max_retries=1, echo=echo)
        model = SweepModel(exp, path, opts, echo)
    store = Store(path, model, len(exp.data.observations))
    result = run_estimate(exp.space, exp.data, store, exp.method)
    text = write_outputs(path, exp, result)
    if exp.method.grid_check:
        text = _grid_check(exp, path, result, text, grid_model or given, options, echo)
    return result, text


def _grid_check(
    exp: Experiment,
    path: Path,
    result: Result,
    text: str,
    model: Any,
    options: Any,
    echo: Callable[[str], None],
) -> str:
    """The estimate repeated at the grid check's resolution; the summary text with its line."""
    from rbcflow.calibration import gridcheck

    n = exp.method.grid_check
    where = path / gridcheck.GRID_DIR
    echo(f"rbcflow calibrate: grid check: the estimate again at R = n = {n} in {where}")
    check, _ = run_calibration(gridcheck.grid_experiment(exp), where, model, options, echo)
    record = gridcheck.grid_errors(result, check, n, where)
    return gridcheck.add_to_outputs(path, record, text)


def design_plan(exp: Experiment, workers: int | None = None) -> tuple[Any, pd.DataFrame]:
    """The design's sweep (resolved and checked: every run's own preflight) and its plan."""
    from rbcflow.calibration.design import design
    from rbcflow.calibration.simulate import build_sweep
    from rbcflow.study.plan import plan_table

    m = exp.method
    sets = [exp.space.from_unit(u) for u in design(exp.space.dim, m.levels, m.max_points, m.seed)]
    sweep = build_sweep(exp, sets, "design")
    return sweep, plan_table(sweep, workers, 1, False)


def calibrate(
    experiment: str | os.PathLike,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    threads_per_run: int = 1,
    scheduler: str | None = None,
    quiet: bool = True,
) -> dict[str, Any]:
    """Estimate membrane parameters from a measurement, as ``rbcflow calibrate``.

    The experiment file (docs/calibration.md) names the load and its run configuration, the
    data (a stretching curve, a loading/relaxation curve, or t_L / t_R with their
    uncertainties) and the parameters to estimate (``cell.kS``, ``cell.mu_m``, ``cell.kalpha``,
    ``cell.kB``) with their bounds. A coarse design over the parameters (log space) is
    simulated as a sweep, a surrogate fitted to it, the surrogate fitted to the data by weighted
    least squares and refined by direct simulations at the optimum until the estimate moves
    less than its own 1-sigma uncertainty. Calling it again with the same ``out`` resumes:
    nothing already simulated is run again.

    Parameters
    ----------
    experiment : str or os.PathLike
        The experiment file (TOML).
    out : str or os.PathLike
        The calibration directory: ``calibration.json``, ``residuals.csv``,
        ``calibration.png``, ``summary.txt``, and the runs under ``runs/<stage>/points/``.
    workers : int or None
        Runs at once on this machine (default: cores / threads_per_run).
    threads_per_run : int
        OpenMP threads of each run.
    scheduler : str or None
        A Dask scheduler address to run on instead of a local pool.
    quiet : bool
        False prints a line per stage and run, and the summary.

    Returns
    -------
    dict
        ``calibration.json``: ``estimate`` (SI values by key), ``intervals`` (``lo95``,
        ``hi95``, ``sd_log10``, ``identifiable``, the ``identified_combinations`` and a
        ``message`` where the data fix only a combination), ``runs`` and ``core_h``.

    Raises
    ------
    rbcflow.errors.ConfigError
        A bad experiment file or data file (one line naming the setting, the value and the
        allowed range), before anything runs.
    """
    from rbcflow.calibration.experiment import load_experiment
    from rbcflow.study.coordinator import SweepOptions

    def echo(line: str) -> None:
        if not quiet:
            print(line)

    opts = SweepOptions(
        workers=workers,
        threads_per_run=threads_per_run,
        scheduler=scheduler,
        max_retries=1,
        echo=echo,
    )
    exp = load_experiment(experiment)
    _, text = run_calibration(exp, out, None, opts, echo)
    echo(text.rstrip())
    return json.loads((Path(out) / "calibration.json").read_text(encoding="utf-8"))
