"""rbcflow: immersed-boundary lattice-Boltzmann simulation of a red blood cell in flow.

Implements Guglietta, Behr, Falcucci & Sbragaglia, "Loading and relaxation dynamics of a red
blood cell", Soft Matter 17 (2021) 5978, with the corrections of docs/model.md.

The Python API (docs/api.md): `run` one loading/relaxation simulation, `load_config`, `sweep`
a parametric study, `report` its figures. Every import inside is lazy, so ``import rbcflow``
stays fast.
"""

from __future__ import annotations

import os
import sys
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

try:
    __version__ = version("rbcflow")
except PackageNotFoundError:  # running from a source tree (tools/devbuild.sh)
    __version__ = "0.1.0+dev"

if TYPE_CHECKING:
    import pandas as pd

    from rbcflow.config import RunConfig

__all__ = ["RunResult", "__version__", "load_config", "report", "run", "sweep"]


def _override_text(value: Any) -> str:
    """A Python value as the text of ``--set KEY=VALUE`` (read back as TOML, else a string)."""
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
    """Read, override and validate a run configuration (``path=None``: the embedded default).

    ``overrides`` are ``"key=value"`` strings as for ``rbcflow run --set``. Returns a frozen
    RunConfig of SI floats (m, s, N, Pa s, N/m, N s/m); bad input raises ConfigError."""
    from rbcflow.config import load_config as _load

    return _load(path, overrides)


@dataclass(frozen=True)
class RunResult:
    """What `run` returns: the run directory and its results."""

    path: Path  # the run directory
    status: str  # "completed", or "interrupted" (resume with rbcflow run --resume path)
    summary: dict[str, Any]  # summary.json: SI values (s, Pa, N s/m, ...), None for a failed fit

    @property
    def timeseries(self) -> pd.DataFrame:
        """timeseries.csv: one row per sample (time_s in s, D, lengths in um, phi_rad in rad)."""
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

    ``config``: a TOML file, a TOML-shaped mapping, or None for the embedded default.
    ``out``: the run directory (default ``rbcflow-<setup>-<time>`` in the current directory).
    ``threads``: OpenMP threads for this run (default: as set before, i.e. all cores).
    Overrides: ``set=["cell.mu_m=1.59e-7 N s/m"]`` and/or keyword arguments with "__" for the
    key's dot, ``cell__mu_m="1.59e-7 N s/m"``, ``load__strength="35 pN"``; values are SI numbers
    or strings with units. Bad input raises ConfigError before any file is written; an unstable
    run raises InstabilityError. SIGINT (Ctrl-C) checkpoints and returns status "interrupted"."""
    import json
    import time

    from rbcflow import _core
    from rbcflow.config import apply_overrides, parse_config
    from rbcflow.io.rundir import prepare_run_directory
    from rbcflow.runner import Runner
    from rbcflow.simulation import Simulation

    items = _overrides(set, overrides)
    if isinstance(config, Mapping):
        names = frozenset(o.partition("=")[0].strip() for o in items)
        cfg = parse_config(apply_overrides(config, items), "<mapping>", names)
    else:
        cfg = load_config(config, items)
    if threads is not None:
        from rbcflow.errors import ConfigError

        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ConfigError("threads", threads, "must be an integer >= 1")
    before = _core.max_threads()
    if threads is not None:
        _core.set_threads(threads)
    try:
        sim = Simulation(cfg)
        path = Path(out or f"rbcflow-{cfg.setup}-{time.strftime('%Y%m%d-%H%M%S')}")
        rundir = prepare_run_directory(path, cfg.to_dict(), __version__)
        code = Runner(cfg, sim, rundir, progress=progress).run()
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

    ``sweep_file``: a sweep TOML file or the same content as a mapping (relative ``base``
    paths then read from the current directory). ``workers`` runs at once on this machine
    (default: cores / threads_per_run), ``threads_per_run`` OpenMP threads each (default 1),
    or ``scheduler``: a Dask scheduler address. The table (one row per point, SI columns;
    docs/study.md) is also in out/results.csv and out/results.parquet. Bad points raise
    ConfigError before anything runs."""
    from rbcflow.sweep import load_sweep
    from rbcflow.sweep_exec import DEFAULT_THREADS_PER_RUN, SweepOptions, run_sweep
    from rbcflow.table import read_table

    spec = load_sweep(sweep_file)
    opts = SweepOptions(
        workers=workers,
        threads_per_run=threads_per_run or DEFAULT_THREADS_PER_RUN,
        scheduler=scheduler,
        max_retries=max_retries,
        echo=(lambda _line: None) if quiet else print,
    )
    run_sweep(spec, out, opts)
    return read_table(out)


def report(directory: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Draw the study's figures and results.md from a sweep directory (``rbcflow report``).

    Returns the figure directory (default ``directory/report``)."""
    from rbcflow.study_report import make_report

    return make_report(directory, out)


_API_OVER_MODULES = frozenset({"report", "sweep"})


class _Package(types.ModuleType):
    """``rbcflow.report`` and ``rbcflow.sweep`` are the API functions above and also submodules
    (rbcflow/report.py, the single-run plot the runner imports; rbcflow/sweep.py). Importing a
    submodule sets it as an attribute of its package; this keeps the functions there, the modules
    staying reachable through ``sys.modules`` (what ``from rbcflow.sweep import ...`` uses)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _API_OVER_MODULES and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
