"""The sweep directory: its layout, the coordinator's state and each point's status.

Layout of a sweep directory DIR:

- ``sweep.json``: the resolved sweep (rbcflow.study.spec); a rerun with the same sweep resumes,
  one that keeps every point of it and adds more grows it (only the new points run), any other
  sweep is refused;
- ``sweep-state.json``: per point the failed attempts, last error, host, threads and (while it
  runs) the process id; written by the coordinator only;
- ``configs/<point>.toml``: the point's resolved configuration, what its run is started from;
- ``points/<point>/``: the point's run directory (summary.json, timeseries.csv, snapshots, ...);
- ``logs/<point>.log``: the run's stdout and stderr, every attempt appended;
- ``results.csv``, ``results.parquet``: the table (rbcflow.study.table), rewritten as points
  finish.

A point's status is read from its run directory: completed (rbcflow-run.json status completed
and summary.json present) points are never started again, interrupted ones (a checkpoint, or a
run killed before one) continue with ``rbcflow run --resume``, a failed run directory is kept as
``points/<point>.failed-<k>`` and the point started afresh, up to ``max_retries`` times.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rbcflow.errors import ConfigError
from rbcflow.io.atomic import atomic_write_json, atomic_write_text
from rbcflow.io.rundir import read_marker
from rbcflow.study.spec import Sweep

SWEEP_FILE = "sweep.json"
STATE_FILE = "sweep-state.json"
LOCK_FILE = ".sweep.lock"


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


def make_sweep_dir(out: Path) -> None:
    """DIR itself, created if missing (before its lock can be taken)."""
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", os.fspath(out), "exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)


def prepare_sweep_dir(out: Path, sweep: Sweep) -> int:
    """Create DIR for a new sweep, or check that it holds this same sweep (resume) or one this
    sweep grows: every point of DIR's with the same name and configuration, and more. Returns
    the number of points added to DIR's sweep (0 for a new sweep or a resume). Call it holding
    DIR's lock (sweep_lock)."""
    make_sweep_dir(out)
    recorded = out / SWEEP_FILE
    added = 0
    if recorded.is_file():
        try:
            old = Sweep.from_dict(json.loads(recorded.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError("--out", os.fspath(out), f"unreadable {SWEEP_FILE} ({exc})") from None
        if old.identity() != sweep.identity():
            new_points = dict(sweep.identity())
            if any(new_points.get(name, None) != cfg for name, cfg in old.identity()):
                raise ConfigError("--out", os.fspath(out), _difference(old, sweep))
            added = len(sweep.points) - len(old.points)
    elif out.is_dir() and any(p.name != LOCK_FILE for p in out.iterdir()):
        raise ConfigError("--out", os.fspath(out), "is not empty and holds no rbcflow sweep")
    for sub in ("points", "configs", "logs"):
        (out / sub).mkdir(exist_ok=True)
    if added or not recorded.is_file():
        atomic_write_json(recorded, sweep.to_dict())
    for p in sweep.points:
        path = out / "configs" / f"{p.name}.toml"
        text = config_toml(p.config)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            atomic_write_text(path, text)
    return added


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
    return (
        f"holds a different sweep ({old.source}: {detail}); a sweep may only add points to "
        "DIR's; use a new --out directory"
    )


def stale_children(out: Path, state: State) -> list[str]:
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
