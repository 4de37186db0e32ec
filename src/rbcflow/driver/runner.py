"""The time loop of one loading/relaxation run, and the run directory it owns.

Outputs in the run directory, each written atomically: summary.json (rbcflow.driver.summary),
timeseries.csv, deformation.png, membrane snapshots and optional fluid fields
(rbcflow.driver.snapshots), a run marker rbcflow-run.json and checkpoints/. The loop advances the
protocol (rbcflow.driver.protocol) in C++ calls of about CALL_WALL_S wall seconds
(rbcflow.driver.pacing) and looks for a pending SIGINT or SIGTERM between two calls: it then
writes a checkpoint and stops; `rbcflow run --resume DIR` continues from the last checkpoint and
gives the same bits as an uninterrupted run with the same thread count (docs/protocol.md,
"Stopping"). A run is started by rbcflow.driver.start.
"""

from __future__ import annotations

import contextlib
import signal
import time
from typing import Any

from rbcflow import _core
from rbcflow.config import RunConfig
from rbcflow.driver.acceleration import AccelerationControl
from rbcflow.driver.checkpoints import remove_stray_temporaries, restore_solver, solver_state
from rbcflow.driver.cost import RunEstimate, estimate_run
from rbcflow.driver.pacing import CALL_WALL_S, CallPacer
from rbcflow.driver.plots import plot_deformation, summary_table
from rbcflow.driver.progress import Progress
from rbcflow.driver.protocol import Criteria, Protocol, ProtocolState
from rbcflow.driver.signals import RunSignals
from rbcflow.driver.snapshots import Snapshots
from rbcflow.driver.summary import build_summary, fit_phases
from rbcflow.driver.testhooks import reached
from rbcflow.errors import OutputError, RbcflowError
from rbcflow.formatting import milliseconds, number
from rbcflow.io.atomic import atomic_write_json
from rbcflow.io.checkpoint import CheckpointError, CheckpointStore
from rbcflow.io.rundir import RunDirectory
from rbcflow.io.timeseries import NAMES as TS_COLUMNS
from rbcflow.io.timeseries import TimeSeries
from rbcflow.solver.simulation import Simulation

TS_FLUSH_WALL_S = 5.0  # rewrite timeseries.csv at most this often (and at every checkpoint)
# The wall-time estimate: this run's own first steps, at least ESTIMATE_STEPS of them and
# ESTIMATE_WALL_S of wall time (short steps are noisy), or ESTIMATE_MAX_S whatever the count.
ESTIMATE_STEPS = 10
ESTIMATE_WALL_S = 1.0
ESTIMATE_MAX_S = 3.0


class Runner:
    """Drives the protocol and owns the run's files."""

    # Wall time one C++ call of lattice steps aims at: the most a signal waits before the run
    # loop sees it (a checkpoint comes on top). A class attribute, so that tests can split the
    # blocks of a tiny run too.
    call_wall_s = CALL_WALL_S

    def __init__(
        self,
        cfg: RunConfig,
        sim: Simulation,
        rundir: RunDirectory,
        progress: bool,
        signals: RunSignals | None = None,
        estimate: RunEstimate | None = None,
    ):
        self.cfg, self.sim, self.rundir = cfg, sim, rundir
        self.signals = signals
        self.estimate = estimate if estimate is not None else estimate_run(cfg)
        self.path = rundir.path
        self.show_progress = progress
        u = sim.units
        self.sample_steps = u.steps(cfg.protocol.sample_interval)
        self.crit = Criteria.for_run(cfg, self.sample_steps * u.time_unit)
        self.timeseries = TimeSeries(self.path / "timeseries.csv")
        self.snapshots = Snapshots(cfg, self.path)
        self.checkpoints = CheckpointStore(self.path / "checkpoints")
        self.state: ProtocolState | None = None
        self.wall_used_s = 0.0  # wall time of earlier sessions of this run

    # ---- checkpoint / resume ---------------------------------------------------------------
    def _checkpoint(self, protocol: Protocol) -> None:
        sim = self.sim
        arrays, meta = solver_state(sim)
        meta.update(
            protocol=protocol.state.to_dict(),
            samples=protocol.state.samples,
            wall_time_s=self._wall_s(),
            threads=_core.max_threads(),
            **self.snapshots.state(),
        )
        self.timeseries.flush()
        self.checkpoints.save(arrays, meta)
        self.last_checkpoint_wall = time.perf_counter()
        reached("checkpoint", self.path, step=sim.steps, pending=self._signal_pending)

    def _signal_pending(self) -> bool:
        return self.signals is not None and self.signals.pending is not None

    def _wall_s(self) -> float:
        return self.wall_used_s + (time.perf_counter() - self.t_start)

    def resume(self) -> None:
        remove_stray_temporaries(self.path)
        try:
            ck = self.checkpoints.load_latest()
        except CheckpointError as exc:
            if "no checkpoint" in str(exc):
                return  # killed before its first checkpoint: start again from t = 0
            raise
        meta = ck.metadata
        restore_solver(self.sim, ck.arrays, meta)
        self.state = ProtocolState.from_dict(meta["protocol"], list(meta["samples"]))
        self.snapshots.restore(meta, self.sim.time_s)
        self.wall_used_s = float(meta["wall_time_s"])
        for row in self.state.samples:
            self.timeseries.append(self._ts_row(row))

    def _ts_row(self, row: dict[str, Any]) -> dict[str, Any]:
        out = {k: row[k] for k in TS_COLUMNS if k in row}
        if "step" not in row:  # samples of checkpoints written before the step was recorded
            out["step"] = int(round(row["time_s"] / self.sim.units.time_unit))
        if "time_acceleration" not in row:
            out["time_acceleration"] = self.sim.units.time_acceleration
        return out

    # ---- the loop --------------------------------------------------------------------------
    def run(self) -> int:
        if self.signals is None:  # used as a library: the run's own handlers, flag-only
            with RunSignals() as signals:
                signals.defer()
                self.signals = signals
                try:
                    return self._run(signals)
                finally:
                    self.signals = None
        return self._run(self.signals)

    def _run(self, signals: RunSignals) -> int:
        self.t_start = time.perf_counter()
        self.last_checkpoint_wall = self.t_start
        marked = self.rundir.marker.get("estimate")
        if isinstance(marked, dict) and marked.get("wall"):
            self.estimate.wall = dict(marked["wall"])  # timed by an earlier session of the run
        try:
            control = (
                AccelerationControl(self.sim.derived.acceleration)
                if self.cfg.numerics.adaptive_acceleration
                else None
            )
            protocol = Protocol(self.sim, self.sample_steps, self.crit, self.state, control)
            code = self._loop(protocol, signals)
            if code is not None:
                return code
            summary = self._finish(protocol)
        except RbcflowError as exc:
            # InstabilityError (exit 3) and every other error the CLI reports
            self.timeseries.flush()
            self.rundir.set_status("failed", error=str(exc))
            raise
        except OSError as exc:
            # an output that cannot be written any more (disk full, directory removed): say
            # which, as one line; the last checkpoint on disk is whole and can be resumed
            with contextlib.suppress(OSError):
                self.rundir.set_status("failed", error=str(exc))
            raise OutputError.from_os("--out", self.path, exc) from None
        self._report(summary)
        return 0

    def _loop(self, protocol: Protocol, signals: RunSignals) -> int | None:
        """Advance the protocol to its end; the exit status if a signal stopped it first."""
        sim = self.sim
        if self.state is None:  # a fresh run: the t = 0 sample and snapshot
            for row in protocol.state.samples:
                self.timeseries.append(self._ts_row(row))
            self.snapshots.write(sim)
            self.snapshots.start()
        self.timeseries.flush()
        self.last_flush = time.perf_counter()
        pacer = CallPacer(self.call_wall_s)
        steps0, t_loop = sim.steps, time.perf_counter()
        with Progress(self.show_progress, self.cfg, sim) as progress:
            while not protocol.done:
                # checked before every C++ call, so a signal waits at most one call
                if signals.pending is not None:
                    return self._interrupt(protocol, signals.pending, progress)
                steps_before, t_call = sim.steps, time.perf_counter()
                self._call(protocol, pacer.allowed, progress)
                pacer.record(sim.steps - steps_before, time.perf_counter() - t_call)
                self._timed(sim.steps - steps0, t_loop)
                self._boundary(protocol)
        if not self.estimate.wall and sim.steps > steps0:  # a run shorter than the timing
            steps = sim.steps - steps0
            self.estimate.set_wall((time.perf_counter() - t_loop) / steps, steps)
        self.timeseries.flush()
        return None

    def _call(self, protocol: Protocol, max_steps: int, progress: Progress) -> None:
        """One C++ call of at most ``max_steps`` steps; a completed block's samples and
        snapshot are written."""
        phase_before = protocol.state.phase
        n_before = len(protocol.state.samples)
        if protocol.advance(max_steps) is None:
            return  # inside a block
        for r in protocol.state.samples[n_before:]:
            self.timeseries.append(self._ts_row(r))
        t = self.sim.time_s
        if protocol.state.phase != phase_before:
            self.snapshots.write(self.sim)
        elif self.snapshots.due(t):
            self.snapshots.write(self.sim)
            self.snapshots.advance_past(t)
        progress.update(protocol)

    def _boundary(self, protocol: Protocol) -> None:
        """Between two C++ calls: the test hooks, the periodic flush and checkpoint."""
        steps = self.sim.steps
        reached("step", self.path, step=steps, pending=self._signal_pending)
        phase = protocol.state.phase
        reached("phase", self.path, step=steps, phase=phase, pending=self._signal_pending)
        now = time.perf_counter()
        if now - self.last_flush > TS_FLUSH_WALL_S:
            self.timeseries.flush()
            self.last_flush = now
        interval = self.cfg.output.checkpoint_interval
        # also within a block: a block of a large lattice can take hours
        if interval > 0 and now - self.last_checkpoint_wall > interval:
            self._checkpoint(protocol)

    def _interrupt(self, protocol: Protocol, signum: int, progress: Progress) -> int:
        progress.stop()
        # said at once: on a large lattice the checkpoint takes a while (disk-bound)
        size = self.estimate.memory_mib["checkpoint"]
        print(
            f"rbcflow: {signal.Signals(signum).name} received: writing a checkpoint "
            f"(~{size:.0f} MiB; a second signal stops without it)",
            flush=True,
        )
        self._checkpoint(protocol)
        self.rundir.set_status("interrupted", signal=signum)
        sim, done = self.sim, protocol.state.block_steps_done
        within = f", {done} of the {protocol.sample_steps} steps to the next sample" if done else ""
        print(
            f"rbcflow: checkpoint written at t = "
            f"{sim.time_s:.6g} s (step {sim.steps}{within}); continue with: "
            f"rbcflow run --resume {self.path}",
            flush=True,
        )
        return 128 + signum

    def _timed(self, steps: int, t0: float) -> None:
        """The wall-time estimate, once enough of this run's own steps were timed: at least
        ESTIMATE_STEPS steps and ESTIMATE_WALL_S seconds, or ESTIMATE_MAX_S whatever the
        step count (a huge lattice). Samples, snapshots and flushes are in the timed wall."""
        wall = time.perf_counter() - t0
        enough = (steps >= ESTIMATE_STEPS and wall >= ESTIMATE_WALL_S) or wall >= ESTIMATE_MAX_S
        if self.estimate.wall or steps == 0 or not enough:
            return
        self.estimate.set_wall(wall / steps, steps)
        print(self.estimate.describe_wall(), flush=True)
        self.rundir.set_status("running", estimate=self.estimate.to_dict())

    # ---- the end ---------------------------------------------------------------------------
    def _finish(self, protocol: Protocol) -> dict[str, Any]:
        cfg = self.cfg
        fits = fit_phases(cfg, protocol.state, self.timeseries.column)
        wall = self._wall_s()
        summary = build_summary(
            cfg, self.sim, protocol, fits, wall, _core.max_threads(), self.estimate.to_dict()
        )
        # the data are plotted even when a fit failed (its curve is then left out)
        plot_deformation(
            self.path / "deformation.png",
            (fits.t_load, fits.y_load),
            (fits.t_relax, fits.y_relax),
            fits.loading,
            fits.relaxation,
            title=f"{cfg.setup}: load {cfg.load.strength:.4g} {cfg.load.unit}, "
            f"mu_m = {cfg.cell.mu_m:.3g} N s/m",
        )
        atomic_write_json(self.path / "summary.json", summary)
        self._checkpoint(protocol)
        # the marker's estimate is the summary's: a run shorter than the timing window set its
        # wall-time figure only at the end
        self.rundir.set_status("completed", wall_time_s=wall, estimate=self.estimate.to_dict())
        return summary

    def _report(self, summary: dict[str, Any]) -> None:
        for hint in summary["limits_to_raise"]:
            print(f"rbcflow: warning: {hint}")
        if self.show_progress:
            from rich.console import Console

            Console().print(summary_table(summary))
        else:
            print(
                f"rbcflow: {self.cfg.setup} done: D_av = {summary['D_av']:.4g}, "
                f"t_L = {milliseconds(summary['t_L'])}, t_R = {milliseconds(summary['t_R'])}, "
                f"t_L/t_R = {number(summary['t_ratio'])}; outputs in {self.path}"
            )
