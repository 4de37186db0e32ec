"""Output places of the commands (`run --out`, `mesh --out`): checked before any work, and
nothing left behind when they cannot be written.

A command that writes under a path first calls ``check_writable``, which creates nothing: it
walks up to the nearest existing ancestor and asks the operating system whether a file can be
created there (a real probe, ``mkstemp`` then unlink, because permission bits say nothing for
root, /proc, read-only mounts or full disks). ``created_dirs`` then makes the missing
directories and, if the block fails, removes exactly those it made (never one that existed).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from rbcflow.errors import OutputError


def check_writable(setting: str, path: str | os.PathLike) -> None:
    """Raise OutputError unless ``path`` (a file or directory still to be made, or an existing
    directory to write into) can be written: it, or its nearest existing ancestor, must be a
    directory that accepts a new file."""
    p = Path(path).absolute()
    # an existing directory (an empty run directory) takes the files itself
    parent = p if p.is_dir() else p.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(setting, path, f"{parent} is not a directory")
    if not parent.exists():
        raise OutputError(setting, path, f"no existing directory above it ({parent})")
    try:
        fd, probe = tempfile.mkstemp(prefix=".rbcflow-probe.", suffix=".tmp", dir=parent)
    except OSError as exc:
        reason = f"cannot create a file in {parent}: {exc.strerror or exc}"
        raise OutputError(setting, path, reason) from None
    os.close(fd)
    os.unlink(probe)


@contextlib.contextmanager
def created_dirs(
    setting: str, directory: str | os.PathLike, target: str | os.PathLike | None = None
) -> Iterator[Path]:
    """Make ``directory`` and its missing parents; if the block raises, remove the directories
    made here (deepest first, with whatever the block wrote into them) and re-raise, an OSError
    as OutputError naming ``setting`` and ``target`` (default: ``directory``)."""
    d = Path(directory)
    missing: list[Path] = []
    q = d.absolute()
    while not q.exists():
        missing.append(q)
        if q == q.parent:
            break
        q = q.parent
    try:
        d.mkdir(parents=True, exist_ok=True)
        yield d
    except BaseException as exc:
        for m in missing:  # deepest first
            _remove_tree(m)
        if isinstance(exc, OSError):
            where = directory if target is None else target
            raise OutputError.from_os(setting, where, exc) from None
        raise


def _remove_tree(p: Path) -> None:
    if not p.exists():
        return
    for child in sorted(p.rglob("*"), key=lambda c: len(c.parts), reverse=True):
        with contextlib.suppress(OSError):
            if child.is_dir() and not child.is_symlink():
                child.rmdir()
            else:
                child.unlink()
    with contextlib.suppress(OSError):
        p.rmdir()
