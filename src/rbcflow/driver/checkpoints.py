"""What a checkpoint holds of the solver, and how a run is put back into that state.

The raw (shifted) lattice populations with their AA parity, the vertex positions, the SLS
internal stresses and the inside-node list, at the step count, with the time acceleration the
state is in and the clock (physical time and step at its last change): a run restarted from them
repeats the uninterrupted one bit for bit at the same thread count (docs/protocol.md,
"Stopping"). The protocol's and the outputs' state travel in the same checkpoint's metadata
(rbcflow.driver.runner).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def solver_state(sim: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and metadata of ``sim`` (a rbcflow.solver.simulation.Simulation) to save."""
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
        # the time unit the state is in, and the clock (a changes during an adaptive run)
        "time_acceleration": sim.units.time_acceleration,
        "clock_time_s": sim.clock_time_s,
        "clock_step": sim.clock_step,
    }
    return arrays, meta


def restore_solver(sim: Any, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Put ``sim`` back into the state `solver_state` saved."""
    steps = int(meta["steps"])
    if "time_acceleration" in meta:  # checkpoints before adaptive a: the config's fixed a
        sim.set_time_unit(
            float(meta["time_acceleration"]), float(meta["clock_time_s"]), int(meta["clock_step"])
        )
    sim.fluid.core.set_storage(
        np.ascontiguousarray(arrays["lattice_storage"]), bool(meta["lattice_odd_parity"])
    )
    sim.fluid.core.set_time_step(steps)
    sim.solver.positions[...] = arrays["positions"]
    sim.membrane.set_viscous_state(arrays["viscous_state"])
    sim.solver.restore(steps, arrays["inside_nodes"])


def remove_stray_temporaries(root: Path) -> None:
    """Delete the temporary files of writes cut short by a kill (io.atomic names them
    ``.<target>.<random>.tmp``, CheckpointStore ``.<name>.prev.npz.link``); the files they
    were to replace are whole, so nothing is lost."""
    for p in sorted(root.rglob(".*")):
        if p.is_file() and p.name.endswith((".tmp", ".link")):
            p.unlink(missing_ok=True)
