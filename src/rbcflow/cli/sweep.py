"""Run a parametric study: `rbcflow sweep SWEEP.toml --out DIR [--workers N] [--dry-run] ...`.

Every point of the sweep file is resolved and validated before anything runs (one bad point
refuses the sweep, exit 2); each then runs as an ordinary `rbcflow run` in DIR/points/<point>/,
locally on --workers processes or on Dask (--scheduler ADDRESS, or the sweep file's [cluster]
table: a dask-jobqueue SLURM/PBS cluster). Rerunning the same command resumes: finished points
are skipped, interrupted ones resumed, failed ones retried up to --max-retries. The table is
DIR/results.csv and DIR/results.parquet; `rbcflow report DIR` draws the figures. Format and
semantics: docs/study.md.
"""

from __future__ import annotations

import argparse
import os

from rbcflow.config import load_unit
from rbcflow.errors import ConfigError
from rbcflow.formatting import load_strength
from rbcflow.study.spec import Sweep


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """Where a sweep's runs go (--workers, --threads-per-run, --scheduler): the options of
    every command that runs sweeps (sweep, calibrate)."""
    from rbcflow.study.coordinator import DEFAULT_THREADS_PER_RUN

    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="runs at once on this machine (default: cores / threads-per-run)",
    )
    p.add_argument(
        "--threads-per-run",
        type=int,
        default=DEFAULT_THREADS_PER_RUN,
        metavar="T",
        help=f"OpenMP threads of each run (default {DEFAULT_THREADS_PER_RUN}: docs/performance.md)",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", help="sweep file (TOML, docs/study.md)")
    p.add_argument("--out", metavar="DIR", help="sweep directory (required unless --dry-run)")
    add_executor_arguments(p)
    p.add_argument(
        "--max-retries",
        type=int,
        default=2,
        metavar="K",
        help="retries of a failed point (default 2)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="resolve and validate every point, print them and the estimated cost, run nothing",
    )


def main(args: argparse.Namespace) -> int:
    from rbcflow.study.coordinator import SweepOptions, default_workers, run_sweep
    from rbcflow.study.spec import load_sweep

    opts = SweepOptions(
        workers=args.workers,
        threads_per_run=args.threads_per_run,
        scheduler=args.scheduler,
        max_retries=args.max_retries,
    )  # checks the options before the points are resolved
    if not args.dry_run and not args.out:
        raise ConfigError("--out", None, "required: the sweep directory (or use --dry-run)")
    sweep = load_sweep(args.sweep)
    if args.dry_run:
        print_plan(sweep, opts.workers or default_workers(opts.threads_per_run), args)
        return 0
    return run_sweep(sweep, args.out, opts)


def print_plan(sweep, workers: int, args: argparse.Namespace) -> None:
    for line in format_points(sweep):
        print(line)
    n = len(sweep.points)
    dup = sum(len(p.aliases) for p in sweep.points)
    est, mx = sweep.est_core_hours, sweep.max_core_hours
    cores = os.cpu_count() or 1
    used = min(cores, workers * args.threads_per_run)
    where = (
        f"on Dask ({args.scheduler or 'cluster ' + str(sweep.cluster['kind'])})"
        if (args.scheduler or sweep.cluster)
        else f"here: {workers} x {args.threads_per_run} thread(s) on {cores} cores"
    )
    print(
        f"{sweep.name}: {n} runs"
        + (f" (listed {n + dup} times: {dup} repeat{'s' * (dup == 1)} a point)" if dup else "")
        + f", estimated {est:.3g} core-hours at the reference speed (at most {mx:.3g} if every "
        f"phase runs to its max time); {where}"
    )
    if not (args.scheduler or sweep.cluster):
        from rbcflow.driver.speed import speed_factor

        t = args.threads_per_run
        here = max(1, min(workers, used // t))
        factor, per_step = speed_factor(t)
        print(
            f"this machine: {1e3 * per_step:.3g} ms per step of a tiny run at {t} thread(s), "
            f"{factor:.2f} x the reference: ~{factor * est:.3g} core-hours"
        )
        print(
            f"estimated wall time here: {factor * sweep.wall_hours(here, t):.3g} h "
            f"(at most {factor * sweep.wall_hours(here, t, expected=False):.3g} h); "
            f"on a 64-core node as fast, 64 x 1 thread: {factor * sweep.wall_hours(64):.3g} h "
            f"(its longest point: "
            f"{factor * max((p.est_core_s for p in sweep.points), default=0) / 3600:.3g} h)"
        )


def format_points(sweep: Sweep) -> list[str]:
    """One line per point for ``--dry-run``: name, load, sigma, conversion, cost."""
    lines = []
    for p in sweep.points:
        load = p.config["load"]["strength"]
        shown = load_strength(load, load_unit(p.setup))
        conv = f"  [{p.conversion}]" if p.conversion else ""
        also = f"  (also listed as {', '.join(p.aliases)}: runs once)" if p.aliases else ""
        lines.append(
            f"{p.name}: load {shown}, sigma {p.sigma_Pa:.4g} Pa, mu_m {p.config['cell']['mu_m']:g}"
            f" N s/m, ~{p.est_steps:,} steps (<= {p.max_steps:,}), "
            f"~{p.est_core_s / 3600:.3g} core-h{conv}{also}"
        )
    return lines
