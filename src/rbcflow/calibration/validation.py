"""Calibration by recovery: `rbcflow validate calibration [--quick] [--case NAME] [--out DIR]`.

Each case (rbcflow.calibration.recovery.CASES) makes a synthetic experiment with the solver at
known parameters, on a finer grid than the calibration's runs (R = n = 6 against 5; --quick: 5
against 4), adds noise at the level of optical-tweezers data (diameters +-0.5 um, times +-10 %,
seeded), writes its data and experiment file into DIR/<case>/ and calibrates it as
`rbcflow calibrate` would (DIR/<case>/calibration/). One record per estimated parameter: the true
value, the estimate, its 95 % interval, whether the truth lies inside, the number of parameter
sets simulated, the runs and the core-hours (the calibration's, and the synthetic data's
apart). A case passes when every parameter is identified and its truth lies inside its
interval. The cases:

- stretch-kS: kS from a static stretching curve, five forces 5-70 pN, mu_m held at 0;
- tR-mu_m: mu_m from a recovery time t_R at 35 pN, kS known;
- curve-mu_m: mu_m from D(t) of one loading and relaxation at 70 pN, kS known;
- curve-kS-mu_m: kS and mu_m together from the diameters' loading and relaxation at 70 pN.

A rerun with the same DIR resumes (the synthetic sweep, the seeded noise and the calibration).
Measured on one worker of a 2-core machine beside other runs: 2-6 minutes per case, 15 for the
four; --quick about 2.5 minutes per case (docs/validation.md, "Calibration by recovery").
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rbcflow.calibration.recovery import CASES, NOISE, RESOLUTIONS, Case, make_experiment
from rbcflow.errors import ConfigError

COLUMNS = ["case", "parameter", "true", "estimate", "lo95", "hi95", "inside", "simulations",
           "runs", "core_h", "synthetic_core_h", "grid", "passed"]  # fmt: skip


def _core_h(runs: list[Path]) -> float:
    total = 0.0
    for r in runs:
        try:
            s = json.loads((r / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        total += float(s.get("wall_time_s") or 0.0) * int(s.get("threads") or 1) / 3600.0
    return total


def case_records(case: Case, result: dict[str, Any], extra: dict[str, Any]) -> list[dict]:
    """One record per estimated parameter from a case's calibration.json."""
    ints = result["intervals"]
    records = []
    for key, true in case.truth.items():
        lo, hi = ints["lo95"][key], ints["hi95"][key]
        identified = bool(ints["identifiable"][key]) and lo is not None and hi is not None
        inside = identified and lo <= true <= hi
        records.append(
            {
                "case": case.name,
                "parameter": key,
                "true": true,
                "estimate": result["estimate"][key],
                "lo95": lo,
                "hi95": hi,
                "sd_log10": ints["sd_log10"][key],
                "error_sd": (
                    math.log10(result["estimate"][key] / true) / ints["sd_log10"][key]
                    if identified and ints["sd_log10"][key]
                    else None
                ),
                "inside": inside,
                "identifiable": identified,
                "simulations": result["simulations"],
                "runs": result["runs_count"],
                "core_h": result["core_h"],
                "converged": result["converged"],
                "message": ints["message"],
                "passed": inside,
                **extra,
            }
        )
    return records


def run_case(
    case: Case, out: Path, quick: bool, seed: int, options: Any, echo: Any
) -> list[dict[str, Any]]:
    """Make the case's synthetic experiment in ``out``, calibrate it, return its records."""
    from rbcflow.calibration.api import run_calibration
    from rbcflow.calibration.experiment import load_experiment

    start = time.monotonic()
    fine, coarse = RESOLUTIONS[quick]
    echo(f"rbcflow validate calibration: {case.name}: synthetic data at R = n = {fine}")
    path = make_experiment(case, out, quick, seed, options)
    exp = load_experiment(path)
    echo(f"rbcflow validate calibration: {case.name}: calibration at R = n = {coarse}")
    _, text = run_calibration(exp, out / "calibration", None, options, echo)
    echo(text.rstrip())
    result = json.loads((out / "calibration" / "calibration.json").read_text(encoding="utf-8"))
    synthetic = sorted((out / "synthetic" / "points").iterdir())
    extra = {
        "grid": f"{fine} -> {coarse}",
        "kind": case.kind,
        "noise": dict(NOISE),
        "seed": seed,
        "synthetic_core_h": _core_h(synthetic),
        "wall_s_this_session": time.monotonic() - start,
        "out": os.fspath(out),
    }
    return case_records(case, result, extra)


def pick_cases(names: list[str] | None) -> list[Case]:
    """The cases named by --case (all when none); ConfigError on an unknown name."""
    if not names:
        return list(CASES.values())
    for name in names:
        if name not in CASES:
            raise ConfigError("--case", name, f"one of {', '.join(CASES)}")
    return [CASES[n] for n in dict.fromkeys(names)]


def run_checks(
    quick: bool,
    cases: list[Case],
    out: Path,
    workers: int | None = None,
    seed: int = 1,
    echo: Any = None,
) -> list[dict[str, Any]]:
    """Every case's records, each case in ``out``/<case>/."""
    from rbcflow.study.coordinator import SweepOptions

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    tell = echo or say
    options = SweepOptions(workers=workers, max_retries=1, echo=tell)
    records: list[dict[str, Any]] = []
    for case in cases:
        records += run_case(case, out / case.name, quick, seed, options, tell)
    return records


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the records as JSON")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="coarser grids: synthetic R = n = 5, calibration at 4 (default 6 and 5)",
    )
    parser.add_argument(
        "--case",
        action="append",
        metavar="NAME",
        help=f"run only this case (repeatable): {', '.join(CASES)}",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="keep the cases' runs here (a rerun resumes); default: a temporary directory",
    )
    parser.add_argument("--workers", type=int, default=None, help="runs at once (default: cores)")
    parser.add_argument("--seed", type=int, default=1, help="the noise's and designs' seed")


def main(args: argparse.Namespace) -> int:
    from rbcflow.validation.report import exit_status, print_records

    cases = pick_cases(args.case)
    if args.out is not None:
        recs = run_checks(args.quick, cases, Path(args.out).resolve(), args.workers, args.seed)
    else:
        with tempfile.TemporaryDirectory(prefix="rbcflow-validate-calibration-") as tmp:
            recs = run_checks(args.quick, cases, Path(tmp), args.workers, args.seed)
    print_records(recs, COLUMNS, args.json, "calibration by recovery")
    return exit_status(recs)
