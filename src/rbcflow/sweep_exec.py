"""Running a sweep: each point as an ordinary `rbcflow run` in its own directory.

Layout of a sweep directory DIR:

- ``sweep.json``: the resolved sweep (rbcflow.sweep); a rerun with the same sweep resumes, a
  different sweep is refused;
- ``sweep-state.json``: per point the failed attempts, last error, host, threads and (while it
  runs) the process id; written by the coordinator only;
- ``configs/<point>.toml``: the point's resolved configuration, what its run is started from;
- ``points/<point>/``: the point's run directory (summary.json, timeseries.csv, snapshots, ...);
- ``logs/<point>.log``: the run's stdout and stderr, every attempt appended;
- ``results.csv``, ``results.parquet``: the table (rbcflow.table), rewritten as points finish.

A point's status is read from its run directory: completed (rbcflow-run.json status completed
and summary.json present) points are never started again, interrupted ones (a checkpoint, or a
run killed before one) continue with ``rbcflow run --resume``, a failed run directory is kept as
``points/<point>.failed-<k>`` and the point started afresh, up to ``max_retries`` times.

Locally the runs are child processes, ``workers`` at a time; on a cluster they are Dask
distributed tasks (an existing scheduler, or a dask-jobqueue SLURM/PBS cluster) that each start
the same child process on a worker, so DIR must be on a file system the workers share. SIGINT or
SIGTERM to the sweep is forwarded to the running children, which checkpoint and stop; the table
is written and the sweep exits with 128 + the signal number.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rbcflow
from rbcflow.errors import ConfigError
from rbcflow.io.atomic import atomic_write_json, atomic_write_text
from rbcflow.io.rundir import read_marker
from rbcflow.sweep import Sweep

SWEEP_FILE = "sweep.json"
STATE_FILE = "sweep-state.json"
LOCK_FILE = ".sweep.lock"
POLL_S = 0.2
# The default split of the machine: one run per core, each on one thread (docs/performance.md:
# 2 runs x 1 thread gave more runs per hour than 1 run x 2 threads on the 2-core machine).
DEFAULT_THREADS_PER_RUN = 1


def default_workers(threads_per_run: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, threads_per_run))


# --------------------------------------------------------------------------------------------
# Directory, state and point status


def config_toml(cfg: Mapping[str, Any]) -> str:
    """A resolved configuration (RunConfig.to_dict(): str, int, float, lists) as TOML text."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)  # repr of a finite float is valid TOML and reads back to the same bits
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    lines = [f"{k} = {value(v)}" for k, v in cfg.items() if not isinstance(v, Mapping)]
    for section, sub in cfg.items():
        if isinstance(sub, Mapping):
            lines += ["", f"[{section}]"]
            lines += [f"{k} = {value(v)}" for k, v in sub.items() if v is not None]
    return "\n".join(lines) + "\n"


def point_dir(out: Path, name: str) -> Path:
    return out / "points" / name


def disk_status(path: Path) -> str:
    """done | interrupted | failed | pending | blocked, from a point's run directory.

    A marker still saying "running" belongs to a run that was killed (the sweep lock says no
    other sweep runs it): it resumes like an interrupted one. "blocked": something that is not
    an rbcflow run sits where the run directory must go."""
    if not path.exists():
        return "pending"
    if not path.is_dir():
        return "blocked"
    try:
        marker = read_marker(path)
    except ConfigError:
        return "blocked"
    if marker is None:
        return "pending" if not any(path.iterdir()) else "blocked"
    status = marker.get("status")
    if status == "completed":
        return "done" if (path / "summary.json").is_file() else "failed"
    if status in ("interrupted", "running"):
        return "interrupted"
    return "failed"


@dataclass
class State:
    path: Path
    points: dict[str, dict[str, Any]] = field(default_factory=dict)
    sessions: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> State:
        if not path.is_file():
            return cls(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(
                "--out", os.fspath(path.parent), f"unreadable {STATE_FILE} ({exc})"
            ) from None
        return cls(path, dict(d.get("points", {})), list(d.get("sessions", [])))

    def entry(self, name: str) -> dict[str, Any]:
        return self.points.setdefault(name, {"failures": 0})

    def save(self) -> None:
        atomic_write_json(self.path, {"points": self.points, "sessions": self.sessions})


@contextlib.contextmanager
def sweep_lock(out: Path) -> Iterator[None]:
    """Hold DIR/.sweep.lock for the sweep's lifetime: two sweeps must not run one DIR's points."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, documented
        yield
        return
    fh = open(out / LOCK_FILE, "a+")  # noqa: SIM115 - held until the context ends
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(
                "--out", os.fspath(out), "another rbcflow sweep is running in this directory"
            ) from None
        yield
    finally:
        fh.close()


def prepare_sweep_dir(out: Path, sweep: Sweep) -> None:
    """Create DIR for a new sweep, or check that it holds this same sweep (resume)."""
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", os.fspath(out), "exists and is not a directory")
    recorded = out / SWEEP_FILE
    if recorded.is_file():
        try:
            old = Sweep.from_dict(json.loads(recorded.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError("--out", os.fspath(out), f"unreadable {SWEEP_FILE} ({exc})") from None
        if old.identity() != sweep.identity():
            raise ConfigError("--out", os.fspath(out), _difference(old, sweep))
    elif out.is_dir() and any(p.name != LOCK_FILE for p in out.iterdir()):
        raise ConfigError("--out", os.fspath(out), "is not empty and holds no rbcflow sweep")
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("points", "configs", "logs"):
        (out / sub).mkdir(exist_ok=True)
    if not recorded.is_file():
        atomic_write_json(recorded, sweep.to_dict())
    for p in sweep.points:
        path = out / "configs" / f"{p.name}.toml"
        text = config_toml(p.config)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            atomic_write_text(path, text)


def _difference(old: Sweep, new: Sweep) -> str:
    old_names = [p.name for p in old.points]
    new_names = [p.name for p in new.points]
    if old_names != new_names:
        gone = sorted(set(old_names) - set(new_names))
        added = sorted(set(new_names) - set(old_names))
        detail = f"points only in DIR: {gone[:3]}, only in the new sweep: {added[:3]}"
        if not gone and not added:
            detail = "the same points in another order"
    else:
        changed = [a.name for a, b in zip(old.points, new.points, strict=True) if a != b]
        detail = f"point {changed[0]} has another configuration"
    return f"holds a different sweep ({old.source}: {detail}); use a new --out directory"


def _stale_children(out: Path, state: State) -> list[str]:
    """Points whose child from an earlier sweep process still runs on this host."""
    host = socket.gethostname()
    alive = []
    for name, e in state.points.items():
        pid = e.get("pid")
        if not pid or e.get("host") != host:
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if os.fspath(point_dir(out, name)) in cmd:
            alive.append(f"{name} (pid {pid})")
    return alive


# --------------------------------------------------------------------------------------------
# One point: the child process (runs in a local thread or in a Dask worker)


def execute_point(task: Mapping[str, Any], stop: Callable[[], bool] | str | None = None) -> dict:
    """Run one attempt of a point as ``python -m rbcflow run`` and wait for it.

    ``task``: name, out (sweep DIR), threads, action ("fresh" | "resume"), attempt. ``stop``:
    a callable, or the name of a distributed.Event, that says the sweep is stopping: the child is
    then sent SIGINT (it checkpoints and exits). Returns the attempt's outcome (exit code, host,
    wall time, error text), never raises for a failed run."""
    name, out = str(task["name"]), Path(task["out"])
    should_stop = _stop_checker(stop)
    if should_stop():
        return {"name": name, "started": False}
    rundir, log = point_dir(out, name), out / "logs" / f"{name}.log"
    cmd = [sys.executable, "-m", "rbcflow", "--threads", str(task["threads"]), "run"]
    if task["action"] == "resume":
        cmd += ["--resume", os.fspath(rundir)]
    else:
        cmd += [os.fspath(out / "configs" / f"{name}.toml"), "--out", os.fspath(rundir)]
    cmd.append("--no-progress")
    env = dict(os.environ)
    # the child imports the rbcflow this process runs (a source tree or an installed package)
    root = os.fspath(Path(rbcflow.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    env["OMP_NUM_THREADS"] = str(task["threads"])
    t0 = time.time()
    with open(log, "ab") as fh:
        fh.write(
            f"=== attempt {task['attempt']} ({task['action']}) on {socket.gethostname()} at "
            f"{time.strftime('%Y-%m-%dT%H:%M:%S')}: {' '.join(cmd)}\n".encode()
        )
        fh.flush()
        start = fh.tell()
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
        report = task.get("on_start")
        if callable(report):
            report(name, proc.pid)
        forwarded = False
        last_check = 0.0
        while proc.poll() is None:
            now = time.monotonic()
            if not forwarded and now - last_check >= float(task.get("stop_poll_s", POLL_S)):
                last_check = now
                if should_stop():
                    proc.send_signal(signal.SIGINT)
                    forwarded = True
            time.sleep(POLL_S)
    rc = proc.returncode
    return {
        "name": name,
        "started": True,
        "rc": rc,
        "host": socket.gethostname(),
        "wall_s": time.time() - t0,
        "stopped": forwarded,
        "error": None if rc == 0 else _error_text(log, start, rc),
    }


def _stop_checker(stop: Callable[[], bool] | str | None) -> Callable[[], bool]:
    if stop is None:
        return lambda: False
    if callable(stop):
        return stop
    from distributed import Event

    event = Event(stop)
    return event.is_set


def _error_text(log: Path, start: int, rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    try:
        with open(log, "rb") as fh:
            fh.seek(start)
            lines = fh.read().decode("utf-8", "replace").splitlines()
    except OSError:
        lines = []
    lines = [ln.strip() for ln in lines if ln.strip()]
    for ln in reversed(lines):
        if ln.startswith("rbcflow: error:"):
            return ln.removeprefix("rbcflow: error:").strip()
    return (lines[-1] if lines else "no output") + f" (exit status {rc})"


# --------------------------------------------------------------------------------------------
# Executors: the same submit/poll interface for the local pool and Dask


class _Local:
    def __init__(self, workers: int):
        self.capacity = workers
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rbcflow-point")
        self._stop = threading.Event()
        self.stop_arg: Any = self._stop.is_set

    def submit(self, task: dict) -> Future:
        return self.pool.submit(execute_point, task, self.stop_arg)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class _Dask:
    def __init__(self, scheduler: str | None, cluster: Mapping[str, Any] | None, threads: int):
        try:
            from distributed import Client, Event
        except ImportError:
            raise ConfigError(
                "--scheduler" if scheduler else "cluster",
                scheduler or dict(cluster or {}),
                "needs Dask distributed: pip install 'rbcflow[cluster]'",
            ) from None
        self._cluster = None
        self.resources: dict[str, int] | None = None
        if scheduler is not None:
            target: Any = scheduler
        else:
            target = self._cluster = _jobqueue_cluster(dict(cluster or {}), threads)
            self.resources = {"cores": threads}
        try:
            self.client = Client(target, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(
                "--scheduler", scheduler, f"cannot reach the Dask scheduler ({exc})"
            ) from None
        self.capacity = math.inf
        self.stop_arg = f"rbcflow-sweep-stop-{uuid.uuid4().hex}"
        self._event = Event(self.stop_arg, client=self.client)

    def submit(self, task: dict) -> Any:
        key = f"rbcflow-{task['name']}-{task['attempt']}-{uuid.uuid4().hex[:8]}"
        return self.client.submit(
            execute_point, task, self.stop_arg, key=key, pure=False, resources=self.resources
        )

    def stop(self) -> None:
        self._event.set()

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _jobqueue_cluster(spec: dict[str, Any], threads: int) -> Any:
    try:
        import dask_jobqueue
    except ImportError:
        raise ConfigError(
            "cluster.kind", spec.get("kind"), "needs dask-jobqueue: pip install 'rbcflow[cluster]'"
        ) from None
    kind = spec.pop("kind")
    jobs = int(spec.pop("jobs", 1))
    cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[kind]
    cores = int(spec["cores"])
    # one worker process per job; its "cores" resource makes the scheduler start only as many
    # runs on it at once as it has cores for at `threads` OpenMP threads each
    spec.setdefault("processes", 1)
    per_worker = max(threads, cores // int(spec["processes"]))
    spec["worker_extra_args"] = [
        *spec.get("worker_extra_args", []),
        "--resources",
        f"cores={per_worker}",
    ]
    try:
        cluster = cls(**spec)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            "cluster", {"kind": kind, **spec}, f"rejected by dask-jobqueue: {exc}"
        ) from None
    cluster.scale(jobs=jobs)
    return cluster


# --------------------------------------------------------------------------------------------
# The coordinator


@dataclass
class SweepOptions:
    workers: int | None = None
    threads_per_run: int = DEFAULT_THREADS_PER_RUN
    scheduler: str | None = None
    max_retries: int = 2
    echo: Callable[[str], None] = print


def run_sweep(sweep: Sweep, out: str | os.PathLike, opts: SweepOptions) -> int:
    """Run (or resume) every point of ``sweep`` in ``out``; the exit status of the sweep.

    0: every point done; 1: some point failed after its retries; 128 + n: stopped by signal n."""
    from rbcflow.table import write_table

    if opts.threads_per_run < 1:
        raise ConfigError("--threads-per-run", opts.threads_per_run, "must be >= 1")
    if opts.max_retries < 0:
        raise ConfigError("--max-retries", opts.max_retries, "must be >= 0")
    if opts.workers is not None and opts.workers < 1:
        raise ConfigError("--workers", opts.workers, "must be >= 1")
    out = Path(out).resolve()
    prepare_sweep_dir(out, sweep)
    with sweep_lock(out):
        state = State.load(out / STATE_FILE)
        stale = _stale_children(out, state)
        if stale:
            raise ConfigError(
                "--out",
                os.fspath(out),
                f"runs of an earlier sweep process still run: {', '.join(stale)}; wait for "
                "them or stop them (kill -INT PID: they checkpoint)",
            )
        return _coordinate(sweep, out, state, opts, write_table)


def _coordinate(sweep: Sweep, out: Path, state: State, opts: SweepOptions, write_table) -> int:
    threads = opts.threads_per_run
    todo: list[str] = []
    for p in sweep.points:
        status = disk_status(point_dir(out, p.name))
        e = state.entry(p.name)
        e.pop("pid", None)
        if status == "done":
            continue
        if status in ("failed", "blocked") and e["failures"] > opts.max_retries:
            continue  # out of retries (a rerun with a larger --max-retries tries again)
        todo.append(p.name)
    counts = {s: 0 for s in ("done", "todo")}
    counts["todo"] = len(todo)
    counts["done"] = sum(disk_status(point_dir(out, p.name)) == "done" for p in sweep.points)
    session = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": socket.gethostname(),
        "threads_per_run": threads,
        "executor": "dask" if (opts.scheduler or sweep.cluster) else "local",
    }
    running: set[str] = set()
    lock = threading.Lock()

    def on_start(name: str, pid: int) -> None:
        with lock:
            state.entry(name).update(pid=pid, host=socket.gethostname(), threads=threads)
            state.save()

    def table() -> None:
        write_table(out, sweep, state, running=running)

    if opts.scheduler or sweep.cluster:
        executor: _Local | _Dask = _Dask(opts.scheduler, sweep.cluster, threads)
        session["scheduler"] = opts.scheduler or f"dask-jobqueue {sweep.cluster['kind']}"  # type: ignore[index]
    else:
        workers = opts.workers or default_workers(threads)
        executor = _Local(workers)
        session["workers"] = workers
    state.sessions.append(session)
    state.save()
    opts.echo(
        f"rbcflow sweep {sweep.name}: {len(sweep.points)} points, {counts['done']} done, "
        f"{counts['todo']} to run ({session.get('workers', 'dask')} x {threads} thread(s)); "
        f"outputs in {out}"
    )
    table()

    stop_signal: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        if not stop_signal:
            stop_signal.append(signum)
            executor.stop()

    old: dict[int, Any] = {}
    with contextlib.suppress(ValueError):  # not the main thread (the API in a thread): no handler
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, on_signal)
    inflight: dict[Any, str] = {}
    failed_final: set[str] = set()
    try:
        queue = list(todo)
        while queue or inflight:
            while queue and len(inflight) < executor.capacity and not stop_signal:
                name = queue.pop(0)
                task = _task(out, name, threads, state, opts)
                if isinstance(executor, _Local):
                    task["on_start"] = on_start
                inflight[executor.submit(task)] = name
                running.add(name)
            finished = [f for f in inflight if f.done()]
            for fut in finished:
                name = inflight.pop(fut)
                running.discard(name)
                retry = _record(fut, name, out, state, opts, bool(stop_signal))
                if retry:
                    queue.append(name)
                elif disk_status(point_dir(out, name)) in ("failed", "blocked"):
                    failed_final.add(name)
                with lock:
                    state.save()
                table()
            if stop_signal and not inflight:
                break
            if not finished:
                time.sleep(POLL_S)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        executor.close()
        running.clear()
        session["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        with lock:
            state.save()
        table()
    done = sum(disk_status(point_dir(out, p.name)) == "done" for p in sweep.points)
    failed = [
        p.name
        for p in sweep.points
        if p.name in failed_final or (disk_status(point_dir(out, p.name)) in ("failed", "blocked"))
    ]
    opts.echo(
        f"rbcflow sweep {sweep.name}: {done} of {len(sweep.points)} points done, "
        f"{len(failed)} failed; table in {out / 'results.csv'}"
    )
    if stop_signal:
        opts.echo(
            f"rbcflow sweep: {signal.Signals(stop_signal[0]).name} received: running points "
            "checkpointed; rerun the same command to continue"
        )
        return 128 + stop_signal[0]
    return 1 if failed else 0


def _task(out: Path, name: str, threads: int, state: State, opts: SweepOptions) -> dict:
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
