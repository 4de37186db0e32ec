"""rbcflow: immersed-boundary lattice-Boltzmann simulation of a red blood cell in flow.

Implements Guglietta, Behr, Falcucci & Sbragaglia, "Loading and relaxation dynamics of a red
blood cell", Soft Matter 17 (2021) 5978, with the corrections of docs/model.md.

The Python API (docs/api.md): `run` one loading/relaxation simulation, `load_config`, `sweep`
a parametric study, `report` its figures, `calibrate` membrane parameters against a
measurement. Every import inside is lazy, so ``import rbcflow`` stays fast. Values go in as SI
numbers or strings with a unit ("35 pN") and come out as SI floats.

Examples
--------
>>> import rbcflow
>>> cfg = rbcflow.load_config(None, ["load.strength=20 pN"])
>>> cfg.setup, cfg.load.strength
('stretch', 2e-11)
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rbcflow._version import __version__
from rbcflow.calibration.api import calibrate  # its body in the subpackage (docs/calibration.md)

if TYPE_CHECKING:
    import pandas as pd

    from rbcflow.config import RunConfig

__all__ = [
    "RunResult", "__version__", "calibrate", "load_config", "plan", "report", "run", "sweep"
]  # fmt: skip


def _override_text(value: Any) -> str:
    """Write a Python value as the text of ``--set KEY=VALUE`` (TOML, else a string)."""
    import json

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return str(value)


def _overrides(set_: Sequence[str] | None, kwargs: Mapping[str, Any]) -> list[str]:
    items = list(set_ or [])
    items += [f"{k.replace('__', '.')}={_override_text(v)}" for k, v in kwargs.items()]
    return items


def load_config(path: str | os.PathLike | None = None, overrides: Sequence[str] = ()) -> RunConfig:
    """Read, override and validate a run configuration.

    Parameters
    ----------
    path : str or os.PathLike or None
        A TOML run configuration (docs/configuration.md); None for the embedded default
        (``rbcflow.config.DEFAULT_TOML``, what ``rbcflow run`` uses without CONFIG).
    overrides : sequence of str
        ``"key=value"`` strings as for ``rbcflow run --set``, applied in order, e.g.
        ``["cell.mu_m=1.59e-7 N s/m", "numerics.radius_lattice=6"]``. A value is an SI number
        or a string with a unit.

    Returns
    -------
    rbcflow.config.RunConfig
        The frozen, validated configuration; every quantity an SI float (m, s, N, Pa s, N/m,
        N m, N s/m, 1/s), ``box.size`` a tuple of three lengths in m.

    Raises
    ------
    rbcflow.errors.ConfigError
        An unknown key, a wrong type or dimension, a value out of range, malformed TOML or a
        missing file; the message names the source, the key, the value and what is allowed.

    Examples
    --------
    >>> import rbcflow
    >>> cfg = rbcflow.load_config(None, ["cell.mu_m=1.59e-7 N s/m", "load.strength=20 pN"])
    >>> cfg.cell.mu_m, cfg.load.strength, cfg.load.unit
    (1.59e-07, 2e-11, 'N')
    >>> cfg = rbcflow.load_config(None, ["numerics.radius_lattice=5"])
    >>> round(cfg.lattice_spacing * 1e6, 3)  # dx = r / R, in um
    0.782
    """
    from rbcflow.config import load_config as _load

    return _load(path, overrides)


@dataclass(frozen=True)
class RunResult:
    """What `run` returns: the run directory and its results.

    Attributes
    ----------
    path : pathlib.Path
        The run directory: summary.json, timeseries.csv, deformation.png, membrane.pvd and
        snapshots/membrane_*.vtp (ParaView), checkpoints/ (docs/protocol.md).
    status : str
        ``"completed"``, or ``"interrupted"`` after SIGINT (Ctrl-C) or SIGTERM: the run wrote a
        checkpoint and ``rbcflow run --resume PATH`` continues it.
    summary : dict
        summary.json (empty when interrupted): SI values, e.g. ``D_av`` (-), ``t_L``, ``t_R``
        (s), ``delta_L``, ``delta_R`` (-), ``sigma_Pa`` (Pa), ``mu_m`` (N s/m), ``kS`` (N/m),
        each fitted value with ``_err``; None for a fit that failed. ``loading`` and
        ``relaxation`` say whether each phase converged and why it stopped.

    Examples
    --------
    >>> result = rbcflow.run(None, "one-run", numerics__radius_lattice=5,
    ...                      numerics__mesh_frequency=5, protocol__max_load_time="3 ms",
    ...                      protocol__max_relax_time="3 ms")  # doctest: +SKIP
    >>> result.status, result.summary["t_L"]  # doctest: +SKIP
    ('completed', 0.00145...)
    >>> result.timeseries[["time_s", "phase", "D"]].tail(2)  # doctest: +SKIP
    """

    path: Path  # the run directory
    status: str  # "completed", or "interrupted" (resume with rbcflow run --resume path)
    summary: dict[str, Any]  # summary.json: SI values (s, Pa, N s/m, ...), None for a failed fit

    @property
    def timeseries(self) -> pd.DataFrame:
        """timeseries.csv as a DataFrame, one row per sample.

        Columns: ``time_s`` (s, from the switch-on of the load), ``step``, ``phase``
        (``"loading"`` or ``"relaxation"``), ``D`` (Taylor deformation, -), the semi-axes
        ``a1_um``, ``a2_um``, ``a3_um`` and the calipers ``caliper_axial_um``,
        ``caliper_transverse_um`` (um), ``area_um2`` (um^2), ``volume_um3`` (um^3), the
        centroid ``centroid_x_um``, ``centroid_y_um``, ``centroid_z_um`` (um) and ``phi_rad``,
        the angle of the tracked vertex (rad). Shape: (samples, 15).
        """
        import pandas as pd

        return pd.read_csv(self.path / "timeseries.csv")


def run(
    config: str | os.PathLike | Mapping[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    *,
    threads: int | None = None,
    progress: bool = False,
    set: Sequence[str] | None = None,  # noqa: A002 - the name of the CLI option
    **overrides: Any,
) -> RunResult:
    """Run one loading/relaxation simulation in this process, as ``rbcflow run`` does.

    The load is switched on at t = 0 until D(t) is steady (or ``protocol.max_load_time``),
    then off until D has decayed (or ``protocol.max_relax_time``); t_L and t_R are fitted
    (docs/protocol.md, docs/fitting.md).

    Parameters
    ----------
    config : str or os.PathLike or Mapping or None
        A TOML file, a TOML-shaped mapping (``{"setup": "stretch", "load": {"strength":
        "35 pN"}}``), or None for the embedded default (a coarse stretching run).
    out : str or os.PathLike or None
        The run directory, created (an existing non-empty one is refused). Default
        ``rbcflow-<setup>-<YYYYmmdd-HHMMSS>`` in the current directory.
    threads : int or None
        OpenMP threads for this run (>= 1); default: as set before, i.e. all cores.
    progress : bool
        Show the progress bar on the terminal.
    set : sequence of str or None
        ``"key=value"`` overrides as for ``--set``, e.g. ``["cell.mu_m=1.59e-7 N s/m"]``.
    **overrides
        More overrides as keyword arguments, ``__`` standing for the key's dot:
        ``cell__mu_m="1.59e-7 N s/m"``, ``load__strength="35 pN"``,
        ``numerics__radius_lattice=6``. Values are SI numbers or strings with a unit.

    Returns
    -------
    RunResult
        The run directory, the status and the summary (SI values).

    Raises
    ------
    rbcflow.errors.ConfigError
        Bad input, or a setting the solver's guards refuse (Mach number, particle Reynolds
        number, membrane stiffness at this lattice), before any file is written.
    rbcflow.errors.InstabilityError
        The run went unstable (NaN, a vertex leaving the box).

    Examples
    --------
    A coarse run of a few tens of seconds on two cores (its phases stop at 3 ms, before they
    are steady; the summary flags it):

    >>> import rbcflow
    >>> result = rbcflow.run(
    ...     None, "one-run", threads=2, numerics__radius_lattice=5,
    ...     numerics__mesh_frequency=5, protocol__max_load_time="3 ms",
    ...     protocol__max_relax_time="3 ms",
    ... )  # doctest: +SKIP
    >>> result.summary["D_av"], result.summary["t_L"], result.summary["t_R"]  # doctest: +SKIP
    (0.1077..., 0.00145..., 0.00353...)
    """
    import json

    from rbcflow import _core
    from rbcflow.config import apply_overrides, parse_config
    from rbcflow.driver.start import new_run

    items = _overrides(set, overrides)
    if isinstance(config, Mapping):
        names = frozenset(o.partition("=")[0].strip() for o in items)
        cfg = parse_config(apply_overrides(config, items), "<mapping>", names)
    else:
        cfg = load_config(config, items)
    if threads is not None:
        from rbcflow.errors import check_count

        check_count("threads", threads)
    before = _core.max_threads()
    if threads is not None:
        _core.set_threads(threads)
    try:
        runner = new_run(cfg, out, progress, None)
        path = runner.path
        code = runner.run()
    finally:
        _core.set_threads(before)
    if code != 0:
        return RunResult(path, "interrupted", {})
    summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
    return RunResult(path, "completed", summary)


def sweep(
    sweep_file: str | os.PathLike | Mapping[str, Any],
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    threads_per_run: int | None = None,
    scheduler: str | None = None,
    max_retries: int = 2,
    quiet: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a sweep, as ``rbcflow sweep``; returns the results table.

    Every point runs as an ordinary ``rbcflow run`` in a child process, in
    ``out/points/<point>/``. Calling it again with the same ``out`` resumes: finished points
    are kept, interrupted ones continue from their checkpoint, failed ones are retried.

    Parameters
    ----------
    sweep_file : str or os.PathLike or Mapping
        A sweep TOML file (docs/study.md) or the same content as a mapping: a base
        configuration plus ``grid`` (a product over keys) and/or ``points``; relative ``base``
        paths of a mapping are read from the current directory.
    out : str or os.PathLike
        The sweep directory (created; one that holds a different sweep is refused).
    workers : int or None
        Runs at once on this machine (default: cores / threads_per_run).
    threads_per_run : int or None
        OpenMP threads of each run (default 1).
    scheduler : str or None
        A Dask scheduler address (``"tcp://HOST:8786"``) to run the points on instead of a local
        pool; needs ``rbcflow[cluster]``.
    max_retries : int
        Retries of a failed point.
    quiet : bool
        False prints one line per finished point.

    Returns
    -------
    pandas.DataFrame
        The results table, shape (points, columns), one row per point, SI columns:
        ``point``, ``status``, ``load`` (N or 1/s), ``sigma_Pa`` (Pa), ``mu_m`` (N s/m),
        ``kS`` (N/m), ``D_av``, ``t_L``, ``t_R`` (s), ... (docs/study.md); NaN for a failed
        fit. Also written to ``out/results.csv`` and ``out/results.parquet``.

    Raises
    ------
    rbcflow.errors.ConfigError
        A bad sweep file or point, before anything runs.

    Examples
    --------
    >>> sweep = {
    ...     "setup": "stretch",
    ...     "numerics": {"radius_lattice": 5, "mesh_frequency": 5, "time_acceleration": 6},
    ...     "protocol": {"max_load_time": "1 ms", "max_relax_time": "1 ms"},
    ...     "load": {"strength": "35 pN"},
    ...     "grid": {"load.strength": ["20 pN", "35 pN"]},
    ... }
    >>> table = rbcflow.sweep(sweep, "two-points", workers=2)  # doctest: +SKIP
    >>> table[["point", "status", "sigma_Pa", "D_av"]]  # doctest: +SKIP
    """
    from rbcflow.study.coordinator import DEFAULT_THREADS_PER_RUN, SweepOptions, run_sweep
    from rbcflow.study.spec import load_sweep
    from rbcflow.study.table import read_table

    opts = SweepOptions(
        workers=workers,
        threads_per_run=DEFAULT_THREADS_PER_RUN if threads_per_run is None else threads_per_run,
        scheduler=scheduler,
        max_retries=max_retries,
        echo=(lambda _line: None) if quiet else print,
    )  # checks the options before the points are resolved
    spec = load_sweep(sweep_file)
    run_sweep(spec, out, opts)
    return read_table(out)


def plan(
    sweep_file: str | os.PathLike | Mapping[str, Any],
    *,
    workers: int | None = None,
    threads_per_run: int = 1,
    measure_speed: bool = False,
) -> pd.DataFrame:
    """Tell what a sweep will run and cost, as ``rbcflow sweep FILE --dry-run``; run nothing.

    Parameters
    ----------
    sweep_file : str or os.PathLike or Mapping
        A sweep TOML file or the same content as a mapping (as for `sweep`).
    workers : int or None
        Runs at once for the wall-time estimate (default: cores / threads_per_run).
    threads_per_run : int
        OpenMP threads of each run.
    measure_speed : bool
        Also time a tiny run here (about a second, as the dry run does) and put how much
        slower or faster than the reference this machine steps in ``attrs["speed_factor"]``
        (multiply the core-hours and wall times by it).

    Returns
    -------
    pandas.DataFrame
        One row per point: ``point``, ``setup``, ``load`` (N or 1/s), ``sigma_Pa`` (Pa),
        ``mu_m`` (N s/m), ``time_acceleration`` (the setting: a number or "auto"),
        ``est_steps``, ``max_steps`` and ``est_core_h``, ``max_core_h`` (the estimate of
        docs/study.md, "What a point costs"; max: every phase to its time limit; at the
        reference machine's speed). ``attrs`` holds the totals: ``est_core_h``,
        ``max_core_h``, ``wall_h`` (on ``workers`` runs at once) and ``wall_h_64`` (64 runs of
        1 thread at once).

    Raises
    ------
    rbcflow.errors.ConfigError
        A bad sweep file or point.
    """
    from rbcflow.study.plan import plan_table
    from rbcflow.study.spec import load_sweep

    return plan_table(load_sweep(sweep_file), workers, threads_per_run, measure_speed)


def report(directory: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Draw the study's figures and results.md from a sweep directory (``rbcflow report``).

    Every figure the table allows is drawn (PNG and PDF, SI axes; the list is in
    docs/study.md); a figure whose points are missing is skipped and results.md says what it
    needs.

    Parameters
    ----------
    directory : str or os.PathLike
        A sweep directory written by `sweep` (it holds results.csv and points/).
    out : str or os.PathLike or None
        Where the figures go (default ``directory/report``).

    Returns
    -------
    pathlib.Path
        The figure directory: ``fig1_deformation.png``, ..., ``results.md``, ``shape.gif``.

    Examples
    --------
    >>> figures = rbcflow.report("two-points")  # doctest: +SKIP
    >>> sorted(p.name for p in figures.glob("*.png"))  # doctest: +SKIP
    """
    from rbcflow.study.report import make_report

    return make_report(directory, out)
