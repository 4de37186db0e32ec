"""How fast this machine steps, against the reference of the cost model (rbcflow.driver.cost).

The step counts of an estimate hold on any machine; the time a step takes does not: the same
coupled step took 0.19 ms on one core of an AMD EPYC (Zen 5) and 0.34 ms on the machine the
committed study ran on, both with another run on the second core. The dry run of a sweep
therefore times a tiny coupled run here (stretching, R = n = 5: 8100 nodes, 252 vertices; a
few hundred steps, about a second with its set-up) at the sweep's threads per run, and scales
the reference cost by what it measured. It is a reading of this machine as it is now: another
job running beside it slows it, and it says so only through the number.
"""

from __future__ import annotations

import math
import time

from rbcflow import _core
from rbcflow.config import load_config
from rbcflow.driver.cost import CORE_S_PER_NODE, CORE_S_PER_VERTEX

PROBE = [
    "numerics.radius_lattice=5",
    "numerics.mesh_frequency=5",
    "numerics.time_acceleration=6",
    "cell.mu_m=0",
]
WARM_STEPS = 50
TIMED_STEPS = 400
# The probe's bare steps against a whole run's wall time per step (which the reference counts:
# its samples, outputs and set-up too): on the Zen 5 the probe took 0.143-0.154 ms a step with a
# run on the other core, and that machine's runs of the same lattice 0.186 ms (the fit of 40
# runs' wall time per step, 8.83 ns per node and 0.455 us per vertex): 0.78.
PROBE_SHARE = 0.78


def speed_factor(threads: int = 1) -> tuple[float, float]:
    """(measured / reference core-seconds per step, the measured wall seconds per step) of a
    tiny coupled run here at ``threads`` OpenMP threads."""
    from rbcflow.solver.simulation import Simulation

    sim = Simulation(load_config(None, PROBE))
    before = _core.max_threads()
    _core.set_threads(threads)
    try:
        sim.set_load(True, switch=True)
        sim.advance(WARM_STEPS)
        t0 = time.perf_counter()
        sim.advance(TIMED_STEPS)
        per_step = (time.perf_counter() - t0) / TIMED_STEPS
    finally:
        _core.set_threads(before)
    nodes = math.prod(sim.box.shape)
    reference = CORE_S_PER_NODE * nodes + CORE_S_PER_VERTEX * sim.membrane.nv
    return per_step * threads / (PROBE_SHARE * reference), per_step
