"""Estimate membrane parameters from a measurement: `rbcflow calibrate EXPERIMENT.toml --out DIR`.

The experiment file names the load and its run configuration, the data (a stretching curve, a
loading/relaxation curve, or t_L / t_R with uncertainties) and the parameters to estimate with
their bounds; everything is checked before anything runs (a bad file: exit 2, one line). A
coarse design is simulated as a sweep in DIR/runs/ (locally on --workers processes, or on Dask),
a surrogate fitted to it, the data fitted, and direct simulations made at the optimum until the
estimate moves less than its uncertainty. DIR gets calibration.json, residuals.csv,
calibration.png and summary.txt; rerunning the same command resumes. --dry-run prints the
design's runs and their estimated cost. Format and method: docs/calibration.md.
"""

from __future__ import annotations

import argparse

from rbcflow.cli.sweep import add_executor_arguments
from rbcflow.config import load_unit
from rbcflow.errors import ConfigError
from rbcflow.formatting import load_strength


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", help="experiment file (TOML, docs/calibration.md)")
    p.add_argument("--out", metavar="DIR", help="calibration directory (required unless --dry-run)")
    add_executor_arguments(p)
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check the experiment, print the design's runs and their cost, run nothing",
    )


def main(args: argparse.Namespace) -> int:
    from rbcflow.calibration.api import run_calibration
    from rbcflow.calibration.experiment import load_experiment
    from rbcflow.study.coordinator import SweepOptions

    opts = SweepOptions(
        workers=args.workers,
        threads_per_run=args.threads_per_run,
        scheduler=args.scheduler,
        max_retries=1,
    )  # checks the options
    if not args.dry_run and not args.out:
        raise ConfigError("--out", None, "required: the calibration directory (or use --dry-run)")
    exp = load_experiment(args.experiment)
    if args.dry_run:
        print_plan(exp, args.workers)
        return 0
    _, text = run_calibration(exp, args.out, None, opts)
    print(text, end="")
    return 0


def print_plan(exp, workers: int | None) -> None:
    from rbcflow.calibration.api import design_plan

    sweep, table = design_plan(exp, workers)
    keys = exp.space.keys
    sets = len(table) // max(1, len(exp.data.loads))
    for p in sweep.points:
        values = ", ".join(
            f"{k.split('.')[-1]} {p.config['cell'][k.split('.')[-1]]:.4g}" for k in keys
        )
        load = load_strength(p.config["load"]["strength"], load_unit(exp.setup))
        print(
            f"{p.name}: {values}, load {load}, "
            f"~{p.est_steps:,} steps, ~{p.est_core_s / 3600:.3g} core-h"
        )
    per_set = table.attrs["est_core_h"] / max(1, sets)
    more = exp.method.max_iterations + int(exp.method.check_weakest)
    print(
        f"{exp.name}: design of {sets} parameter set(s) x {len(exp.data.loads)} load(s) = "
        f"{len(table)} runs, estimated {table.attrs['est_core_h']:.3g} core-hours at the "
        f"reference speed (wall {table.attrs['wall_h']:.3g} h here); then up to {more} more "
        f"set(s) near the optimum, ~{per_set:.3g} core-hours each"
    )
