"""The pre-run step estimate against measured runs (issue 25; docs/study.md, "What a point costs").

    python benchmarks/cost_model.py                 # the committed study, docs/results/results.csv
    python benchmarks/cost_model.py --earlier       # the earlier quick study (R = 5, fixed a)
    python benchmarks/cost_model.py RUN_DIR ...     # finished runs (their summary.json)

For each point: the measured steps, the estimate of rbcflow.driver.cost.estimate_run for the same
configuration (the run's own resolved configuration where there is a summary.json, else the
example of its load with the table's settings and the committed study's protocol), and their
ratio. The last line counts the points outside a factor 1.5.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from rbcflow.config import RunConfig
from rbcflow.config.reading import load_config
from rbcflow.driver.cost import estimate_run

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "results" / "results.csv"  # examples/paper-r8.toml, adaptive a
# the quick study committed before it (examples/paper-quick.toml as it then was: R = 5, fixed a)
EARLIER = ROOT / "benchmarks" / "data" / "paper-quick-r5-fixed-a.csv"


def committed_points(table: Path = COMMITTED) -> list[tuple[str, object, int]]:
    """(label, config, measured steps) of a committed study's table (tests/driver/
    test_duration.py checks the model on them too)."""
    # the protocol limits of both studies: 1 s, and 0.12 s and 0.04 s at the ten and thirty
    # times stiffer kS of their Fig. 6 points
    out = []
    with open(table, newline="") as fh:
        for r in csv.DictReader(fh):
            if not r["steps"]:
                continue
            kS = float(r["kS"])
            limit = "1 s" if kS < 1e-5 else ("0.12 s" if kS < 1e-4 else "0.04 s")
            unit = "N" if r["setup"] == "stretch" else "1/s"
            ov = [
                f"numerics.radius_lattice={int(float(r['radius_lattice']))}",
                f"numerics.mesh_frequency={int(float(r['mesh_frequency']))}",
                f'cell.mu_m="{r["mu_m"]} N s/m"',
                f'cell.kS="{r["kS"]} N/m"',
                f"numerics.time_acceleration={r['time_acceleration'] or 'auto'}",
                f'protocol.max_load_time="{limit}"',
                f'protocol.max_relax_time="{limit}"',
                f'load.strength="{r["load"]} {unit}"',
            ]
            cfg = load_config(ROOT / "examples" / f"{r['setup']}.toml", ov)
            label = f"{r['setup']} {float(r['load']):.3g} mu_m={float(r['mu_m']):.3g} kS={kS:.2g}"
            out.append((label, cfg, int(r["steps"])))
    return out


def _from_runs(dirs: list[str]) -> list[tuple[str, object, int]]:
    out = []
    for d in dirs:
        s = json.loads((Path(d) / "summary.json").read_text())
        out.append((Path(d).name, RunConfig.from_dict(s["config"]), int(s["steps"])))
    return out


def main() -> None:
    args = sys.argv[1:]
    if args == ["--earlier"]:
        points = committed_points(EARLIER)
    else:
        points = _from_runs(args) if args else committed_points()
    print("| point | a | measured steps | estimated | estimate / measured |")
    print("|---|---|---|---|---|")
    outside = 0
    for label, cfg, steps in points:
        est = estimate_run(cfg)  # type: ignore[arg-type]
        ratio = est.steps_expected / steps
        outside += not (1 / 1.5 <= ratio <= 1.5)
        print(
            f"| {label} | {est.time_acceleration} | {steps} | {est.steps_expected} | {ratio:.2f} |"
        )
    print(f"\n{len(points) - outside} of {len(points)} points within a factor 1.5")


if __name__ == "__main__":
    main()
