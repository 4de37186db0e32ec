"""Adaptive time acceleration against fixed a: steps, wall time and results (issue 25).

    python benchmarks/adaptive_acceleration.py run OUT [--only NAME ...] [--threads N]
    python benchmarks/adaptive_acceleration.py table OUT
    python benchmarks/adaptive_acceleration.py saved OUT

`run` makes one `rbcflow run` per case below into OUT/<name> (a case already completed is
skipped, an interrupted one resumed), `table` compares each adaptive run with its fixed-a
reference: steps, wall time, D_av, t_L, t_R, t~ = t_L/t_R and the largest |D_auto - D_fixed| over
the samples (the reference interpolated onto the adaptive run's times, each phase from its own
start), in units of D_av. `saved` lists the mu_m = 0 points' steps and wall times at the fixed
a of a study and adaptive; a fixed-a run not made is derived from the adaptive run (its phase
durations over a dt at that a, its wall time per step), marked so. docs/validation.md,
"Adaptive time acceleration", quotes both tables.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# the paper sweep's protocol (examples/paper.toml) and no snapshots
COMMON = [
    'protocol.max_load_time="2 s"',
    'protocol.max_relax_time="2 s"',
    "output.snapshot_interval=0",
    'output.fluid_output="none"',
]


def _res(r: int) -> list[str]:
    return [f"numerics.radius_lattice={r}", f"numerics.mesh_frequency={r}"]


M0 = ['cell.mu_m="0 N s/m"']
CASES: dict[str, tuple[str, list[str]]] = {}
for R in (5, 8):
    for a in ("auto", 5):
        tag = "auto" if a == "auto" else f"a{a}"
        val = '"auto"' if a == "auto" else str(a)
        acc = [f"numerics.time_acceleration={val}"]
        CASES[f"shs10-m0-R{R}-{tag}"] = ("shear", [*M0, "load.strength=10", *_res(R), *acc])
        CASES[f"shs1.23-m0-R{R}-{tag}"] = ("shear", [*M0, "load.strength=1.23", *_res(R), *acc])
        CASES[f"frm10-m0-R{R}-{tag}"] = ("fourroll", [*M0, "load.strength=10", *_res(R), *acc])
    for a in ("auto", 6, 2):
        tag = "auto" if a == "auto" else f"a{a}"
        val = '"auto"' if a == "auto" else str(a)
        acc = [f"numerics.time_acceleration={val}"]
        CASES[f"sts5-m0-R{R}-{tag}"] = ("stretch", [*M0, "load.strength=5e-12", *_res(R), *acc])
    for a in ("auto", 60, 20):
        tag = "auto" if a == "auto" else f"a{a}"
        val = '"auto"' if a == "auto" else str(a)
        acc = [f"numerics.time_acceleration={val}"]
        CASES[f"sts35-m159-R{R}-{tag}"] = ("stretch", [*_res(R), *acc])
        CASES[f"shs41.7-m159-R{R}-{tag}"] = ("shear", [*_res(R), *acc])
        CASES[f"frm50-m159-R{R}-{tag}"] = ("fourroll", [*_res(R), *acc])


def run(out: Path, only: list[str], threads: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name in only or list(CASES):
        base, settings = CASES[name]
        d = out / name
        if (d / "summary.json").exists():
            continue
        if d.exists():
            cmd = ["--resume", str(d)]
        else:
            cmd = [str(EXAMPLES / f"{base}.toml"), "--out", str(d)]
            for s in [*COMMON, *settings]:
                cmd += ["--set", s]
        env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
        print(name, flush=True)
        subprocess.run(
            [sys.executable, "-m", "rbcflow", "--threads", str(threads), "run", "--no-progress"]
            + cmd,
            env=env,
            check=False,
        )


def _series(d: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    with open(d / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for phase in ("loading", "relaxation"):
        t = np.array([float(r["time_s"]) for r in rows if r["phase"] == phase])
        y = np.array([float(r["D"]) for r in rows if r["phase"] == phase])
        out[phase] = (t - t[0], y)
    return out


def table(out: Path) -> None:
    done = {p.name: json.loads((p / "summary.json").read_text()) for p in out.iterdir()
            if (p / "summary.json").exists()}  # fmt: skip
    print("| case | a | steps | wall (s) | D_av | t_L (ms) | t_R (ms) | t~ | max dD / D_av |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in CASES:
        if name not in done or not name.endswith("-auto"):
            continue
        stem = name[: -len("-auto")]
        refs = [n for n in done if n.startswith(stem + "-a") and n != name]
        refs.sort(key=lambda n: float(n.rsplit("-a", 1)[1]))
        auto = _series(out / name)
        for n in [*refs, name]:
            s = done[n]
            worst = ""
            if n != name:
                ref = _series(out / n)
                w = 0.0
                for phase in ("loading", "relaxation"):
                    (ta, da), (tr, dr) = auto[phase], ref[phase]
                    inside = ta <= tr[-1]
                    w = max(w, float(np.abs(np.interp(ta[inside], tr, dr) - da[inside]).max()))
                worst = f"{100 * w / s['D_av']:.2f} %"
            a = n.rsplit("-", 1)[1]
            ts = [
                float(r.get("time_acceleration") or "nan")
                for r in csv.DictReader(open(out / n / "timeseries.csv", newline=""))
            ]
            shown = f"auto ({min(ts):g}-{max(ts):g})" if a == "auto" else a[1:]
            print(
                f"| {stem} | {shown} | {s['steps']} | {s['wall_time_s']:.0f} | {s['D_av']:.5g} | "
                f"{1e3 * s['t_L']:.4g} | {1e3 * s['t_R']:.4g} | {s['t_ratio']:.4g} | {worst} |"
            )


def saved(out: Path) -> None:
    from rbcflow.config import RunConfig
    from rbcflow.solver.units import LatticeUnits

    def wall(x: float) -> str:
        return f"{x / 60:.1f} min" if x >= 60 else f"{x:.0f} s"

    print("| point | R | fixed a | fixed: steps | fixed: wall | adaptive: a | adaptive: steps |"
          " adaptive: wall | steps saved |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    points = [("shs10-m0", "shear, 10 1/s", 5), ("shs1.23-m0", "shear, 1.23 1/s", 5),
              ("frm10-m0", "four-roll, 10 1/s", 5), ("sts5-m0", "stretching, 5 pN", 6)]  # fmt: skip
    for stem, label, a in points:
        for r in (5, 8):
            auto = out / f"{stem}-R{r}-auto" / "summary.json"
            if not auto.exists():
                continue
            s = json.loads(auto.read_text())
            ref = out / f"{stem}-R{r}-a{a}" / "summary.json"
            if ref.exists():
                f = json.loads(ref.read_text())
                steps, secs, tag = f["steps"], f["wall_time_s"], ""
            else:
                dt1 = LatticeUnits.from_config(RunConfig.from_dict(s["config"]), 1.0).time_unit
                t = s["loading"]["duration_s"] + s["relaxation"]["duration_s"]
                steps = round(t / (a * dt1))
                secs, tag = steps * s["wall_time_s"] / s["steps"], " (derived)"
            used = s["time_acceleration"]
            print(
                f"| {label} | {r} | {a} | {steps:,}{tag} | {wall(secs)}{tag} | "
                f"{used['min']:g}-{used['max']:g} | {s['steps']:,} | {wall(s['wall_time_s'])} | "
                f"{steps / s['steps']:.0f}x |"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("run", "table", "saved"))
    ap.add_argument("out", type=Path)
    ap.add_argument("--only", nargs="*", default=[])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if args.what == "run":
        run(args.out, args.only, args.threads)
    elif args.what == "table":
        table(args.out)
    else:
        saved(args.out)


if __name__ == "__main__":
    main()
