"""Worker processes that each import one build of rbcflow and answer one line per request:
what the interleaved A/B scripts (lattice_ab.py, coupled_ab.py) share."""

from __future__ import annotations

import subprocess
import sys


def start(script: str, pkgs: list[str], args: list[str]) -> list[subprocess.Popen]:
    """One ``python -c script PKG *args`` per package, reading requests on stdin."""
    return [
        subprocess.Popen(
            [sys.executable, "-c", script, pkg, *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for pkg in pkgs
    ]


def ask(worker: subprocess.Popen, request: str) -> str:
    """Send one request line and wait for the worker's one-line answer."""
    assert worker.stdin is not None and worker.stdout is not None
    worker.stdin.write(request + "\n")
    worker.stdin.flush()
    return worker.stdout.readline()


def stop(workers: list[subprocess.Popen]) -> None:
    """Close the workers' input (their loops end) and wait for them."""
    for p in workers:
        assert p.stdin is not None
        p.stdin.close()
        p.wait()
