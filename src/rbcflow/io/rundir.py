"""The output directory of a run and its marker file, rbcflow-run.json.

The marker records the rbcflow version, the resolved configuration and the run's status
(running, interrupted, failed, completed), and says that the directory belongs to a run. A new run
refuses a directory that holds another run, or any files at all, so that nothing is overwritten;
``--resume`` requires the marker and a run that has not completed.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rbcflow.errors import ConfigError, OutputError
from rbcflow.io.atomic import atomic_write_json
from rbcflow.io.outplace import created_dirs

MARKER = "rbcflow-run.json"
STATUSES = ("running", "interrupted", "failed", "completed")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


@dataclass
class RunDirectory:
    path: Path
    marker: dict[str, Any]

    @property
    def config(self) -> dict[str, Any]:
        """The resolved configuration recorded when the run started (for RunConfig.from_dict)."""
        return self.marker["config"]

    def set_status(self, status: str, **extra: Any) -> None:
        """Record the run's status (and any extra JSON fields) in the marker, atomically."""
        if status not in STATUSES:
            raise ValueError(f"run status {status!r} not in {STATUSES}")
        self.marker.update(extra)
        self.marker["status"] = status
        self.marker["updated"] = _now()
        atomic_write_json(self.path / MARKER, self.marker)


def read_marker(path: str | os.PathLike) -> dict[str, Any] | None:
    """The marker of the run in directory ``path``, or None if there is none."""
    f = Path(path) / MARKER
    if not f.is_file():
        return None
    try:
        marker = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(
            "--out", os.fspath(path), f"unreadable run marker {MARKER} ({exc})"
        ) from None
    if not isinstance(marker, dict) or "config" not in marker or "status" not in marker:
        raise ConfigError("--out", os.fspath(path), f"{MARKER} is not an rbcflow run marker")
    return marker


def open_run_directory(path: str | os.PathLike) -> RunDirectory:
    """The run in directory ``path``, for ``--resume``, without touching it: it must hold a run
    that has not completed (ConfigError otherwise)."""
    p = Path(path)
    setting = "--resume"
    if p.exists() and not p.is_dir():
        raise ConfigError(setting, os.fspath(p), "exists and is not a directory")
    marker = read_marker(p) if p.is_dir() else None
    if marker is None:
        raise ConfigError(setting, os.fspath(p), f"holds no rbcflow run (no {MARKER})")
    if marker["status"] == "completed":
        raise ConfigError(setting, os.fspath(p), "this run has already completed")
    return RunDirectory(p, marker)


def check_new_run_directory(path: str | os.PathLike) -> None:
    """ConfigError unless ``path`` can take a new run: absent, or an empty directory."""
    p = Path(path)
    setting = "--out"
    if p.exists() and not p.is_dir():
        raise ConfigError(setting, os.fspath(p), "exists and is not a directory")
    if p.is_dir():
        marker = read_marker(p)
        if marker is not None:
            raise ConfigError(
                setting,
                os.fspath(p),
                f"holds another run (status {marker['status']}, started "
                f"{marker.get('created', '?')}); choose a new directory or use --resume",
            )
        if any(p.iterdir()):
            raise ConfigError(setting, os.fspath(p), "is not empty and holds no rbcflow run")


def prepare_run_directory(
    path: str | os.PathLike,
    config: Mapping[str, Any] | None,
    version: str,
    resume: bool = False,
) -> RunDirectory:
    """Create (or, with ``resume``, reopen) a run directory.

    New run: ``path`` must not exist, or be an empty directory; the marker is written with status
    "running". Resume: ``path`` must hold a run that has not completed; its recorded
    configuration is returned (``config`` is ignored and may be None). Anything else is a
    ConfigError naming the directory, before any file is touched. A directory that cannot be
    written is an OutputError, and the directories made for it are removed again.
    """
    p = Path(path)
    if resume:
        rd = open_run_directory(p)
        try:
            rd.set_status("running", resumed=_now(), resumed_by_version=version)
        except OSError as exc:
            raise OutputError.from_os("--resume", os.fspath(p), exc) from None
        return rd
    if config is None:
        raise ValueError("prepare_run_directory: a new run needs its resolved configuration")
    check_new_run_directory(p)
    with created_dirs("--out", p):
        rd = RunDirectory(
            p,
            {
                "rbcflow_version": version,
                "created": _now(),
                "status": "running",
                "config": dict(config),
            },
        )
        rd.set_status("running")
    return rd
