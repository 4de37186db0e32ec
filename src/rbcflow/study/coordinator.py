"""The coordinator of a sweep: which points to run, on which executor, what each attempt gave.

`run_sweep` prepares the sweep directory (rbcflow.study.layout), holds its lock, and hands the
points that are not done to the executor (rbcflow.study.executors) as capacity allows; it records
each attempt's outcome in sweep-state.json, retries a failed point up to ``max_retries`` times
and rewrites the table (rbcflow.study.table) as points finish. SIGINT or SIGTERM to the sweep is
forwarded to the running children, which checkpoint and stop; the table is written and the sweep
exits with 128 + the signal number.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rbcflow.errors import ConfigError, check_count
from rbcflow.study.child import POLL_S
from rbcflow.study.executors import DaskExecutor, LocalExecutor
from rbcflow.study.layout import (
    STATE_FILE,
    State,
    disk_status,
    make_sweep_dir,
    point_dir,
    prepare_sweep_dir,
    stale_children,
    sweep_lock,
)
from rbcflow.study.spec import Sweep
from rbcflow.study.table import write_table

# The default split of the machine: one run per core, each on one thread (docs/performance.md:
# 2 runs x 1 thread gave more runs per hour than 1 run x 2 threads on the 2-core machine).
DEFAULT_THREADS_PER_RUN = 1


def default_workers(threads_per_run: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, threads_per_run))


@dataclass
class SweepOptions:
    """How a sweep runs; checked when made (ConfigError names the command-line option)."""

    workers: int | None = None
    threads_per_run: int = DEFAULT_THREADS_PER_RUN
    scheduler: str | None = None
    max_retries: int = 2
    echo: Callable[[str], None] = print

    def __post_init__(self) -> None:
        check_count("--threads-per-run", self.threads_per_run)
        if self.workers is not None:
            check_count("--workers", self.workers)
        check_count("--max-retries", self.max_retries, lowest=0)


def run_sweep(sweep: Sweep, out: str | os.PathLike, opts: SweepOptions) -> int:
    """Run (or resume) every point of ``sweep`` in ``out``; the exit status of the sweep.

    0: every point done; 1: some point failed after its retries; 128 + n: stopped by signal n."""
    out = Path(out).resolve()
    make_sweep_dir(out)
    with sweep_lock(out):
        added = prepare_sweep_dir(out, sweep)
        if added:
            opts.echo(f"rbcflow sweep {sweep.name}: adds {added} point(s) to the sweep in {out}")
        state = State.load(out / STATE_FILE)
        stale = stale_children(out, state)
        if stale:
            raise ConfigError(
                "--out",
                os.fspath(out),
                f"runs of an earlier sweep process still run: {', '.join(stale)}; wait for "
                "them or stop them (kill -INT PID: they checkpoint)",
            )
        return _Coordinator(sweep, out, state, opts).run()


class _Coordinator:
    """One session of a sweep: its executor, the points in flight, the signal that stops it."""

    def __init__(self, sweep: Sweep, out: Path, state: State, opts: SweepOptions):
        self.sweep, self.out, self.state, self.opts = sweep, out, state, opts
        self.threads = opts.threads_per_run
        self.running: set[str] = set()
        self.lock = threading.Lock()
        self.stop_signal: list[int] = []
        self.failed_final: set[str] = set()

    def _status(self, name: str) -> str:
        return disk_status(point_dir(self.out, name))

    def _todo(self) -> list[str]:
        todo: list[str] = []
        for p in self.sweep.points:
            status = self._status(p.name)
            e = self.state.entry(p.name)
            e.pop("pid", None)
            if status == "done":
                continue
            if status in ("failed", "blocked") and e["failures"] > self.opts.max_retries:
                continue  # out of retries (a rerun with a larger --max-retries tries again)
            todo.append(p.name)
        return todo

    def _start_session(self, todo: list[str]) -> LocalExecutor | DaskExecutor:
        sweep, opts = self.sweep, self.opts
        self.session: dict[str, Any] = {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "host": socket.gethostname(),
            "threads_per_run": self.threads,
            "executor": "dask" if (opts.scheduler or sweep.cluster) else "local",
        }
        executor: LocalExecutor | DaskExecutor
        if opts.scheduler or sweep.cluster:
            executor = DaskExecutor(opts.scheduler, sweep.cluster, self.threads)
            kind = sweep.cluster["kind"] if sweep.cluster else ""
            self.session["scheduler"] = opts.scheduler or f"dask-jobqueue {kind}"
        else:
            workers = opts.workers or default_workers(self.threads)
            executor = LocalExecutor(workers)
            self.session["workers"] = workers
        self.state.sessions.append(self.session)
        self.state.save()
        done = sum(self._status(p.name) == "done" for p in sweep.points)
        opts.echo(
            f"rbcflow sweep {sweep.name}: {len(sweep.points)} points, {done} done, "
            f"{len(todo)} to run ({self.session.get('workers', 'dask')} x {self.threads} "
            f"thread(s)); outputs in {self.out}"
        )
        self._table()
        return executor

    def _table(self) -> None:
        write_table(self.out, self.sweep, self.state, running=self.running)

    def _on_start(self, name: str, pid: int) -> None:
        with self.lock:
            self.state.entry(name).update(pid=pid, host=socket.gethostname(), threads=self.threads)
            self.state.save()

    def run(self) -> int:
        todo = self._todo()
        executor = self._start_session(todo)

        def on_signal(signum: int, _frame: Any) -> None:
            if not self.stop_signal:
                self.stop_signal.append(signum)
                executor.stop()

        old: dict[int, Any] = {}
        with contextlib.suppress(ValueError):  # not the main thread (the API in a thread)
            for s in (signal.SIGINT, signal.SIGTERM):
                old[s] = signal.signal(s, on_signal)
        try:
            self._drive(executor, todo)
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            executor.close()
            self.running.clear()
            self.session["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            with self.lock:
                self.state.save()
            self._table()
        return self._conclude()

    def _drive(self, executor: LocalExecutor | DaskExecutor, todo: list[str]) -> None:
        """Keep the executor full until every point ended or a signal stopped the sweep."""
        queue, inflight = list(todo), {}
        while queue or inflight:
            while queue and len(inflight) < executor.capacity and not self.stop_signal:
                name = queue.pop(0)
                task = _task(self.out, name, self.threads, self.state)
                if isinstance(executor, LocalExecutor):
                    task["on_start"] = self._on_start
                inflight[executor.submit(task)] = name
                self.running.add(name)
            finished = [f for f in inflight if f.done()]
            for fut in finished:
                name = inflight.pop(fut)
                self.running.discard(name)
                stopping = bool(self.stop_signal)
                if _record(fut, name, self.out, self.state, self.opts, stopping):
                    queue.append(name)
                elif self._status(name) in ("failed", "blocked"):
                    self.failed_final.add(name)
                with self.lock:
                    self.state.save()
                self._table()
            if self.stop_signal and not inflight:
                break
            if not finished:
                time.sleep(POLL_S)

    def _conclude(self) -> int:
        sweep, opts = self.sweep, self.opts
        done = sum(self._status(p.name) == "done" for p in sweep.points)
        failed = [
            p.name
            for p in sweep.points
            if p.name in self.failed_final or self._status(p.name) in ("failed", "blocked")
        ]
        opts.echo(
            f"rbcflow sweep {sweep.name}: {done} of {len(sweep.points)} points done, "
            f"{len(failed)} failed; table in {self.out / 'results.csv'}"
        )
        if self.stop_signal:
            opts.echo(
                f"rbcflow sweep: {signal.Signals(self.stop_signal[0]).name} received: running "
                "points checkpointed; rerun the same command to continue"
            )
            return 128 + self.stop_signal[0]
        return 1 if failed else 0


def _task(out: Path, name: str, threads: int, state: State) -> dict:
    path = point_dir(out, name)
    status = disk_status(path)
    e = state.entry(name)
    action = "resume" if status == "interrupted" else "fresh"
    if status == "failed":
        # keep the failed run for its logs and outputs; the retry starts in a clean directory
        k = 1
        while path.with_name(f"{name}.failed-{k}").exists():
            k += 1
        path.rename(path.with_name(f"{name}.failed-{k}"))
    elif status == "pending" and path.is_dir():
        path.rmdir()  # an empty directory left by a run that died before writing its marker
    attempt = int(e.get("attempts", 0)) + 1
    e["attempts"] = attempt
    e["last_action"] = action
    e["threads"] = threads
    return {
        "name": name,
        "out": os.fspath(out),
        "threads": threads,
        "action": action,
        "attempt": attempt,
    }


def _record(
    fut: Any, name: str, out: Path, state: State, opts: SweepOptions, stopping: bool
) -> bool:
    """Store one attempt's outcome; True if the point is to be tried again now."""
    e = state.entry(name)
    e.pop("pid", None)
    try:
        res = fut.result()
    except Exception as exc:  # the attempt itself broke (worker lost, task error), not the run
        res = {"started": True, "rc": None, "error": f"{type(exc).__name__}: {exc}"}
    if not res.get("started"):
        e["attempts"] = max(0, int(e.get("attempts", 1)) - 1)
        return False
    e.update(
        host=res.get("host", e.get("host")),
        wall_time_s=res.get("wall_s"),
        exit_status=res.get("rc"),
    )
    status = disk_status(point_dir(out, name))
    if status == "done":
        e["error"] = None
        opts.echo(f"  done: {name} ({res.get('wall_s', 0):.0f} s)")
        return False
    if stopping and status == "interrupted":
        e["error"] = None
        return False
    e["failures"] = int(e.get("failures", 0)) + 1
    e["error"] = res.get("error") or f"the run ended with status {status}"
    left = opts.max_retries + 1 - e["failures"]
    opts.echo(f"  failed: {name}: {e['error']}" + (f" (retrying, {left} left)" if left else ""))
    return left > 0 and not stopping
