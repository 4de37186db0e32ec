"""Lattice step times of two builds, interleaved, on the examples' boxes.

    python benchmarks/lattice_ab.py PKG_A PKG_B [THREADS] [fp64|fp32] [ROUNDS]

PKG_A and PKG_B are directories that each hold an ``rbcflow`` package with its built extension
(e.g. two checkouts' ``src``). For each box one worker process per build sets up the same
lattice as ``lattice_steps.py`` (two-phase tau field, small random force, moving walls for the
shear box) and the two step in turn, a burst of single (local, streaming) step pairs at a time,
so that both see the same drift of the machine. Prints the median of each step kind per build
and the ratio of the pair times, A over B.
"""

from __future__ import annotations

import json
import sys

import _workers
import numpy as np

BOXES = {
    "stretch R8": (57, 25, 25, False),
    "shear R8": (41, 65, 41, True),
    "fourroll R8": (98, 98, 41, False),
    "stretch R14": (100, 43, 43, False),
}

WORKER = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from rbcflow import _core
threads, precision = int(sys.argv[2]), sys.argv[3]
nx, ny, nz, walls = (int(a) for a in sys.argv[4:8])
_core.set_threads(threads)
cls = {"fp64": _core.lattice.Lattice64, "fp32": _core.lattice.Lattice32}[precision]
lat = cls(nx, ny, nz, _core.lattice.Collision.BGK)
lat.set_tau(0, 1.0)
lat.set_tau(1, 5.0)
lat.phase()[nx // 3 : nx // 2] = 1
lat.force()[...] = 1e-6 * np.random.default_rng(0).standard_normal((nx, ny, nz, 3))
if walls:
    lat.set_walls_z(True, [0.01, 0.0, 0.0], [-0.01, 0.0, 0.0])
lat.init_equilibrium(1.0, [0.0, 0.0, 0.0])
lat.run(20)  # even count: the next step is a local one
for line in sys.stdin:
    local, stream = [], []
    for _ in range(int(line)):
        t0 = time.perf_counter()
        lat.run(1)
        t1 = time.perf_counter()
        lat.run(1)
        t2 = time.perf_counter()
        local.append(t1 - t0)
        stream.append(t2 - t1)
    print(json.dumps([local, stream]), flush=True)
"""


def main(argv: list[str]) -> None:
    a, b = argv[0], argv[1]
    threads = argv[2] if len(argv) > 2 else "2"
    precision = argv[3] if len(argv) > 3 else "fp64"
    rounds = int(argv[4]) if len(argv) > 4 else 40
    for name, box in BOXES.items():
        args = [threads, precision, *(str(int(v)) for v in box)]
        workers = _workers.start(WORKER, [a, b], args)
        times: list[tuple[list[float], list[float]]] = [([], []), ([], [])]
        burst = 10 if box[0] * box[1] * box[2] < 200_000 else 3
        for r in range(rounds):
            for w in (0, 1) if r % 2 == 0 else (1, 0):
                local, stream = json.loads(_workers.ask(workers[w], str(burst)))
                times[w][0].extend(local)
                times[w][1].extend(stream)
        _workers.stop(workers)
        med = [(1e6 * float(np.median(e)), 1e6 * float(np.median(o))) for e, o in times]
        ratio = sum(med[0]) / sum(med[1])
        print(
            f"{name:12s} {precision} {threads} threads: "
            f"A local {med[0][0]:7.1f} streaming {med[0][1]:7.1f} us | "
            f"B local {med[1][0]:7.1f} streaming {med[1][1]:7.1f} us | pair A/B {ratio:.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:])
