"""The `rbcflow` command line.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``main(args) -> int``; this file only wires them together and turns rbcflow's own errors into a
one-line message with a non-zero exit status (never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence

from rbcflow._version import __version__
from rbcflow.errors import RbcflowError, check_count

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("rbcflow.cli.run", "run a loading/relaxation simulation from a TOML config"),
    "mesh": ("rbcflow.cli.mesh", "write the red blood cell rest-shape mesh (VTK PolyData)"),
    "sweep": ("rbcflow.cli.sweep", "run a parametric study (many runs, locally or on Dask)"),
    "report": ("rbcflow.cli.report", "the study's figures and results.md from a sweep's table"),
    "calibrate": ("rbcflow.cli.calibrate", "estimate kS, mu_m from a measurement (simulations)"),
}
VALIDATE: dict[str, tuple[str, str]] = {
    "fluid": ("rbcflow.validation.fluid", "lattice-Boltzmann core against analytic flows"),
    "membrane": ("rbcflow.validation.membrane", "membrane mechanics and shape observables"),
    "coupled": ("rbcflow.validation.coupled", "the coupled immersed-boundary solver"),
    "calibration": ("rbcflow.calibration.validation", "recovery of known kS, mu_m by calibrate"),
}
BENCH: dict[str, tuple[str, str]] = {
    "lbm": ("rbcflow.bench.lbm", "D3Q19 update rate (MLUPS) against the memory-bandwidth bound"),
    "membrane": ("rbcflow.bench.membrane", "membrane force evaluation time"),
    "coupled": ("rbcflow.bench.coupled", "split of one coupled step into its parts"),
}


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _add_group(sub: argparse._SubParsersAction, table: dict[str, tuple[str, str]]) -> None:
    for name, (module, help_text) in table.items():
        if not _available(module):
            continue
        mod = importlib.import_module(module)
        p = sub.add_parser(name, help=help_text, description=(mod.__doc__ or help_text).strip())
        mod.add_arguments(p)
        p.set_defaults(_handler=mod.main)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rbcflow",
        description="Loading and relaxation dynamics of a red blood cell (IB-LBM).",
    )
    parser.add_argument("--version", action="version", version=f"rbcflow {__version__}")
    parser.add_argument(
        "--threads", type=int, default=None, help="OpenMP threads (default: all cores)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_group(sub, COMMANDS)
    val = sub.add_parser("validate", help="validation against analytic and published results")
    _add_group(val.add_subparsers(dest="target", metavar="TARGET", required=True), VALIDATE)
    bench = sub.add_parser("bench", help="performance benchmarks")
    _add_group(bench.add_subparsers(dest="target", metavar="TARGET", required=True), BENCH)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "_handler", None)
    if handler is None:
        if args.command is None and "run" in COMMANDS and _available(COMMANDS["run"][0]):
            # `rbcflow` alone runs the embedded default job.
            return main([*(sys.argv[1:] if argv is None else argv), "run"])
        parser.print_help()
        return 2
    try:
        if args.threads is not None:
            from rbcflow import _core

            _core.set_threads(check_count("--threads", args.threads))
        return int(handler(args) or 0)
    except RbcflowError as exc:
        print(f"rbcflow: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        # a plain Ctrl-C, or rbcflow.errors.Interrupted (SIGINT or SIGTERM with what it stopped)
        signum = int(getattr(exc, "signum", signal.SIGINT))
        detail = f": {exc}" if str(exc) else ""
        print(f"rbcflow: interrupted ({signal.Signals(signum).name}){detail}", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":
    raise SystemExit(main())
