"""Run one loading/relaxation simulation: `rbcflow run [CONFIG] [--out DIR] [--set KEY=VALUE]...`.

Without CONFIG it runs the embedded default (a coarse stretching run). Outputs in DIR, each
written atomically: summary.json, timeseries.csv, deformation.png, membrane snapshots
(snapshots/*.vtp with membrane.pvd), optional fluid fields (fluid/*.vti with fluid.pvd), a run
marker rbcflow-run.json and checkpoints/. SIGINT and SIGTERM write a checkpoint and stop;
`rbcflow run --resume DIR` continues from the last checkpoint and gives the same bits as an
uninterrupted run with the same thread count.
"""

from __future__ import annotations

import argparse
import math
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from rbcflow import __version__, _core
from rbcflow.config import RunConfig, load_config
from rbcflow.errors import ConfigError, InstabilityError, RbcflowError
from rbcflow.fitting import FitError, fit_loading, fit_relaxation, fit_summary
from rbcflow.io.atomic import atomic_write_json
from rbcflow.io.checkpoint import CheckpointError, CheckpointStore
from rbcflow.io.image import write_image_data, write_slice
from rbcflow.io.pvd import PvdCollection
from rbcflow.io.rundir import RunDirectory, prepare_run_directory
from rbcflow.io.timeseries import NAMES as TS_COLUMNS
from rbcflow.io.timeseries import TimeSeries
from rbcflow.io.vtk import write_polydata
from rbcflow.protocol import Criteria, Protocol, ProtocolState
from rbcflow.report import plot_deformation, summary_table
from rbcflow.simulation import Simulation

TS_FLUSH_WALL_S = 5.0  # rewrite timeseries.csv at most this often (and at every checkpoint)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", help="TOML run configuration (default: embedded default)")
    p.add_argument(
        "--out", metavar="DIR", help="output directory (default: rbcflow-<setup>-<time>)"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help='override one key, e.g. --set "cell.mu_m=1.59e-7 N s/m" (repeatable)',
    )
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run in DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    if args.resume:
        if args.config or args.overrides or args.out:
            raise ConfigError("--resume", args.resume, "takes no CONFIG, --set or --out")
        rundir = prepare_run_directory(args.resume, None, __version__, resume=True)
        cfg = RunConfig.from_dict(rundir.config, source=str(Path(args.resume) / "rbcflow-run.json"))
        sim = Simulation(cfg)
        runner = Runner(cfg, sim, rundir, progress=not args.no_progress)
        runner.resume()
    else:
        cfg = load_config(args.config, args.overrides)
        sim = Simulation(cfg)  # every derived setting is checked before the directory is made
        out = args.out or f"rbcflow-{cfg.setup}-{time.strftime('%Y%m%d-%H%M%S')}"
        rundir = prepare_run_directory(out, cfg.to_dict(), __version__)
        runner = Runner(cfg, sim, rundir, progress=not args.no_progress)
    return runner.run()


class Runner:
    """Drives the protocol and owns the run's files."""

    def __init__(self, cfg: RunConfig, sim: Simulation, rundir: RunDirectory, progress: bool):
        self.cfg, self.sim, self.rundir = cfg, sim, rundir
        self.path = rundir.path
        self.show_progress = progress
        u = sim.units
        self.sample_steps = u.steps(cfg.protocol.sample_interval)
        self.crit = Criteria.for_run(cfg, self.sample_steps * u.time_unit)
        self.timeseries = TimeSeries(self.path / "timeseries.csv")
        self.membrane_pvd = PvdCollection(self.path / "membrane.pvd")
        self.fluid_pvd = PvdCollection(self.path / "fluid.pvd")
        self.checkpoints = CheckpointStore(self.path / "checkpoints")
        self.state: ProtocolState | None = None
        self.wall_used_s = 0.0  # wall time of earlier sessions of this run
        self.snapshot_index = 0
        self.next_snapshot_s = 0.0
        self._stop_signal: int | None = None

    # ---- checkpoint / resume ---------------------------------------------------------------
    def _checkpoint(self, protocol: Protocol) -> None:
        sim = self.sim
        # the raw (shifted) populations and the AA parity: a restart from them is bit-identical
        storage = np.empty(sim.fluid.core.storage_size)
        odd = sim.fluid.core.get_storage(storage)
        arrays = {
            "lattice_storage": storage,
            "positions": np.array(sim.solver.positions),
            "viscous_state": sim.membrane.viscous_state(),
            "inside_nodes": np.asarray(sim.solver.inside_nodes, dtype=np.int64),
        }
        meta = {
            "steps": sim.steps,
            "lattice_odd_parity": bool(odd),
            "protocol": protocol.state.to_dict(),
            "samples": protocol.state.samples,
            "snapshot_index": self.snapshot_index,
            "next_snapshot_s": self.next_snapshot_s,
            "wall_time_s": self.wall_used_s + (time.perf_counter() - self.t_start),
            "threads": _core.max_threads(),
        }
        self.timeseries.flush()
        self.checkpoints.save(arrays, meta)
        self.last_checkpoint_wall = time.perf_counter()

    def resume(self) -> None:
        _remove_stray_temporaries(self.path)
        try:
            ck = self.checkpoints.load_latest()
        except CheckpointError as exc:
            if "no checkpoint" in str(exc):
                return  # killed before its first checkpoint: start again from t = 0
            raise
        sim, meta = self.sim, ck.metadata
        sim.fluid.core.set_storage(
            np.ascontiguousarray(ck.arrays["lattice_storage"]), bool(meta["lattice_odd_parity"])
        )
        sim.fluid.core.set_time_step(int(meta["steps"]))
        sim.solver.positions[...] = ck.arrays["positions"]
        sim.membrane.set_viscous_state(ck.arrays["viscous_state"])
        sim.solver.restore(int(meta["steps"]), ck.arrays["inside_nodes"])
        self.state = ProtocolState.from_dict(meta["protocol"], list(meta["samples"]))
        self.snapshot_index = int(meta["snapshot_index"])
        self.next_snapshot_s = float(meta["next_snapshot_s"])
        self.wall_used_s = float(meta["wall_time_s"])
        t = sim.time_s
        for row in self.state.samples:
            self.timeseries.append(self._ts_row(row))
        self.membrane_pvd = _load_or_new(self.path / "membrane.pvd")
        self.membrane_pvd.truncate_after(t)
        self.fluid_pvd = _load_or_new(self.path / "fluid.pvd")
        if self.fluid_pvd.entries:
            self.fluid_pvd.truncate_after(t)

    # ---- outputs ---------------------------------------------------------------------------
    def _ts_row(self, row: dict[str, Any]) -> dict[str, Any]:
        out = {k: row[k] for k in TS_COLUMNS if k in row}
        out["step"] = int(round(row["time_s"] / self.sim.units.time_unit))
        return out

    def _snapshot(self) -> None:
        sim, u = self.sim, self.sim.units
        t = sim.time_s
        name = f"snapshots/membrane_{self.snapshot_index:05d}.vtp"
        to_um = 1e6
        inv = sim.membrane.strain_invariants(np.asarray(sim.solver.positions))
        strain = {"I1": inv[:, 0].copy(), "I2": inv[:, 1].copy()}
        write_polydata(
            self.path / name,
            sim.positions_m() * to_um,
            sim.triangles,
            point_data={
                "force_N": u.newton(1.0) * np.array(sim.solver.vertex_forces),
                "velocity_m_s": u.metres_per_second(1.0) * np.array(sim.solver.vertex_velocities),
            },
            cell_data=strain,
            field_data={"TimeValue": np.array([t])},
        )
        self.membrane_pvd.add(t, name)
        mode = self.cfg.output.fluid_output
        if mode != "none":
            rho, vel = sim.fluid.density(), sim.fluid.velocity()
            fields = {
                "velocity_m_s": u.metres_per_second(1.0) * vel,
                "inside": sim.fluid.phase.astype(np.uint8),
                "density_rel": rho,
            }
            origin = [0.5 * u.dx * to_um] * 3
            fname = f"fluid/fluid_{self.snapshot_index:05d}.vti"
            if mode == "volume":
                write_image_data(self.path / fname, fields, origin, u.dx * to_um, time_s=t)
            else:
                axis = 2 if sim.load.plane == (0, 1) else 1
                index = sim.box.shape[axis] // 2
                write_slice(self.path / fname, fields, axis, index, origin, u.dx * to_um, time_s=t)
            self.fluid_pvd.add(t, fname)
        self.snapshot_index += 1

    # ---- the loop --------------------------------------------------------------------------
    def _on_signal(self, signum: int, _frame: Any) -> None:
        self._stop_signal = signum

    def run(self) -> int:
        cfg, sim = self.cfg, self.sim
        self.t_start = time.perf_counter()
        self.last_checkpoint_wall = self.t_start
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        progress = _Progress(self.show_progress, cfg, sim)
        try:
            protocol = Protocol(sim, self.sample_steps, self.crit, self.state)
            if self.state is None:  # a fresh run: the t = 0 sample and snapshot
                for row in protocol.state.samples:
                    self.timeseries.append(self._ts_row(row))
                self._snapshot()
                self.next_snapshot_s = cfg.output.snapshot_interval or math.inf
            self.timeseries.flush()
            last_flush = time.perf_counter()
            with progress:
                while not protocol.done:
                    phase_before = protocol.state.phase
                    n_before = len(protocol.state.samples)
                    protocol.advance()
                    for row in protocol.state.samples[n_before:]:
                        self.timeseries.append(self._ts_row(row))
                    if protocol.state.phase != phase_before:
                        self._snapshot()
                    elif sim.time_s >= self.next_snapshot_s:
                        self._snapshot()
                        while self.next_snapshot_s <= sim.time_s:
                            self.next_snapshot_s += cfg.output.snapshot_interval
                    now = time.perf_counter()
                    if now - last_flush > TS_FLUSH_WALL_S:
                        self.timeseries.flush()
                        last_flush = now
                    interval = cfg.output.checkpoint_interval
                    if interval > 0 and now - self.last_checkpoint_wall > interval:
                        self._checkpoint(protocol)
                    progress.update(protocol)
                    if self._stop_signal is not None:
                        self._checkpoint(protocol)
                        self.rundir.set_status("interrupted", signal=self._stop_signal)
                        name = signal.Signals(self._stop_signal).name
                        progress.stop()
                        print(
                            f"rbcflow: {name} received: checkpoint written at t = "
                            f"{sim.time_s:.6g} s; continue with: rbcflow run --resume {self.path}"
                        )
                        return 128 + self._stop_signal
            self.timeseries.flush()
            summary = self._finish(protocol)
        except InstabilityError as exc:
            self.timeseries.flush()
            self.rundir.set_status("failed", error=str(exc))
            raise
        except RbcflowError as exc:
            self.timeseries.flush()
            self.rundir.set_status("failed", error=str(exc))
            raise
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        for hint in summary["limits_to_raise"]:
            print(f"rbcflow: warning: {hint}")
        if self.show_progress:
            from rich.console import Console

            Console().print(summary_table(summary))
        else:
            print(
                f"rbcflow: {cfg.setup} done: D_av = {summary['D_av']:.4g}, "
                f"t_L = {_fmt_s(summary['t_L'])}, t_R = {_fmt_s(summary['t_R'])}, "
                f"t_L/t_R = {_fmt(summary['t_ratio'])}; outputs in {self.path}"
            )
        return 0

    def _finish(self, protocol: Protocol) -> dict[str, Any]:
        cfg, sim, st = self.cfg, self.sim, protocol.state
        ts = self.timeseries
        d_av = float(st.D_av)
        t_load, d_load = ts.column("time_s", "loading"), ts.column("D", "loading")
        t_rel, d_rel = ts.column("time_s", "relaxation"), ts.column("D", "relaxation")
        t_rel = t_rel - st.release_time_s
        model = "L2" if cfg.setup == "shear" else "L1"
        fit_errors: list[str] = []
        fit_L = fit_R = None
        try:
            fit_L = fit_loading(t_load, d_load / d_av, model)
        except FitError as exc:
            fit_errors.append(str(exc))
        try:
            fit_R = fit_relaxation(t_rel, d_rel / d_av)
        except FitError as exc:
            fit_errors.append(str(exc))
        # a phase stopped by its time limit keeps its fit (flagged by converged = false)
        fits = fit_summary(fit_L, fit_R)
        loaded = [r for r in st.samples if r["phase"] == "loading"][-1]
        wall = self.wall_used_s + (time.perf_counter() - self.t_start)
        summary: dict[str, Any] = {
            "setup": cfg.setup,
            "load": cfg.load.strength,
            "load_unit": cfg.load.unit,
            "sigma_Pa": sim.sigma(),
            "mu_m": cfg.cell.mu_m,
            "kS": cfg.cell.kS,
            "D_av": d_av,
            **fits,
            "caliper_um": {
                "axial": loaded["caliper_axial_um"],
                "transverse": loaded["caliper_transverse_um"],
            },
            "loading": vars(st.loading),
            "relaxation": vars(st.relaxation),
            "d_rest": protocol.d_rest,
            "limits_to_raise": limit_hints(cfg, st, fit_L, fit_R),
            "shear_oscillation": st.oscillation if cfg.setup == "shear" else None,
            "fits": {
                "loading": None if fit_L is None else fit_L.to_dict(),
                "relaxation": None if fit_R is None else fit_R.to_dict(),
                "errors": fit_errors,
            },
            "steps": sim.steps,
            "wall_time_s": wall,
            "threads": _core.max_threads(),
            "lattice": sim.lattice.to_dict(),
            "inertia": sim.inertia.to_dict(),
            "rbcflow_version": __version__,
            "config": cfg.to_dict(),
        }
        # the data are plotted even when a fit failed (its curve is then left out)
        plot_deformation(
            self.path / "deformation.png",
            (t_load, d_load / d_av),
            (t_rel, d_rel / d_av),
            fit_L,
            fit_R,
            title=f"{cfg.setup}: load {cfg.load.strength:.4g} {cfg.load.unit}, "
            f"mu_m = {cfg.cell.mu_m:.3g} N s/m",
        )
        atomic_write_json(self.path / "summary.json", summary)
        self._checkpoint(protocol)
        self.rundir.set_status("completed", wall_time_s=wall)
        return summary


# Multiples of the fitted time at which the criteria end a phase of the fitted shape: the steady
# test at about 7 loading times (docs/protocol.md), the threshold test at ln(1/threshold)
# relaxation times, each with the stretched exponent, and a quarter more to spare.
LOADING_END_MULTIPLE = 7.4
LIMIT_MARGIN = 1.25


def limit_hints(
    cfg: RunConfig, st: ProtocolState, fit_L: Any | None, fit_R: Any | None
) -> list[str]:
    """One line per phase stopped by its time limit: which limit to raise, and to about what."""
    hints = []
    p = cfg.protocol
    phases = (
        ("loading", st.loading, fit_L, "t_L", "delta_L", LOADING_END_MULTIPLE, p.max_load_time),
        (
            "relaxation",
            st.relaxation,
            fit_R,
            "t_R",
            "delta_R",
            math.log(1.0 / p.relax_threshold),
            p.max_relax_time,
        ),
    )
    for phase, result, fit, t_key, d_key, multiple, limit in phases:
        if result is None or result.converged:
            continue
        key = "protocol.max_load_time" if phase == "loading" else "protocol.max_relax_time"
        wanted = 2.0 * limit
        how = "no fit to go by: doubled"
        if fit is not None and fit.values.get(t_key, 0) > 0 and fit.values.get(d_key, 0) > 0:
            t_fit, delta = fit.values[t_key], fit.values[d_key]
            wanted = max(LIMIT_MARGIN * t_fit * multiple ** (1.0 / delta), 1.2 * limit)
            how = f"from the fit, {t_key} = {t_fit:.3g} s, {d_key} = {delta:.3g}"
        hints.append(
            f"the {phase} stopped at {key} = {limit:.3g} s before it had "
            f"{'become steady' if phase == 'loading' else 'decayed'}; its fit is reported but "
            f"flagged not converged: raise {key} to about {wanted:.2g} s ({how})"
        )
    return hints


def _remove_stray_temporaries(root: Path) -> None:
    """Delete the temporary files of writes cut short by a kill (io.atomic names them
    ``.<target>.<random>.tmp``, CheckpointStore ``.<name>.prev.npz.link``); the files they
    were to replace are whole, so nothing is lost."""
    for p in sorted(root.rglob(".*")):
        if p.is_file() and p.name.endswith((".tmp", ".link")):
            p.unlink(missing_ok=True)


def _load_or_new(path: Path) -> PvdCollection:
    return PvdCollection.load(path) if path.exists() else PvdCollection(path)


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def _fmt_s(v: float | None) -> str:
    return "n/a" if v is None else f"{1e3 * v:.4g} ms"


class _Progress:
    """Progress bar: physical time, phase, current D and the estimated wall time left."""

    def __init__(self, enabled: bool, cfg: RunConfig, sim: Simulation):
        self.enabled = enabled
        self.cfg, self.sim = cfg, sim
        self._bar = None
        self._t0 = time.perf_counter()
        self._steps0 = sim.steps

    def __enter__(self) -> _Progress:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn("[bold]{task.fields[phase]:<10}"),
                BarColumn(),
                TextColumn("t = {task.fields[t_ms]:>8.3f} ms  D = {task.fields[D]:.4f}"),
                TextColumn("left ~ {task.fields[eta]}"),
                TimeElapsedColumn(),
                transient=False,
            )
            self._bar.__enter__()
            self._task = self._bar.add_task(
                "run", total=1.0, phase="loading", t_ms=0.0, D=0.0, eta="?"
            )
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None

    def update(self, protocol: Protocol) -> None:
        if self._bar is None:
            return
        st = protocol.state
        frac = _progress_fraction(protocol)
        wall = time.perf_counter() - self._t0
        eta = "?" if frac <= 0.02 or wall < 1 else f"{wall * (1 - frac) / max(frac, 1e-9):.0f} s"
        row = st.samples[-1]
        self._bar.update(
            self._task,
            completed=frac,
            phase=st.phase,
            t_ms=1e3 * row["time_s"],
            D=row["D"],
            eta=eta,
        )


def _progress_fraction(protocol: Protocol) -> float:
    """A rough fraction of the run done, from the 1 - 1/e time of each phase so far.

    Loading ends near 7.4 t_63 (the steady criterion on an exponential), relaxation near
    ln(1/threshold) t_63; relaxation is taken to last about as long as loading."""
    st = protocol.state
    if st.phase == "done":
        return 1.0
    tl, dl = protocol.phase_arrays("loading")
    if st.phase == "loading":
        if len(dl) < 3 or dl[-1] <= 0:
            return 0.0
        reached = np.nonzero(dl >= (1 - 1 / math.e) * dl[-1])[0]
        t63 = tl[reached[0]] if len(reached) else tl[-1]
        est = max(7.4 * t63, tl[-1])
        return 0.5 * min(1.0, tl[-1] / est)
    tr, dr = protocol.phase_arrays("relaxation")
    tr = tr - tr[0]
    d_av = st.D_av or dr[0]
    below = np.nonzero(dr <= d_av / math.e)[0]
    n_t = math.log(1.0 / protocol.crit.relax_threshold)
    est = n_t * tr[below[0]] if len(below) else max(tl[-1], tr[-1])
    return 0.5 + 0.5 * min(1.0, tr[-1] / max(est, tr[-1], 1e-30))
