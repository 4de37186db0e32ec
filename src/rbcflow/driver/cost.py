"""What a run will cost, told before it starts: lattice size, memory, step count, wall time.

Everything but the wall time comes from the configuration alone, before any array exists, so a
run that cannot fit in memory is refused before its set-up (which would allocate the lattice
first). The memory figures are the sizes of the arrays the run allocates, computed the way the
C++ core and the Python side allocate them (docs/configuration.md, "Cost estimate"):

- resident: the D3Q19 populations (19 arrays of the padded node count, in the chosen precision:
  every z line stored after a ghost node it shares with the line before),
  the force field (3 per node, same precision), the phase field (1 byte per node), the
  four-roll body force (3 float64 per node, kept by the solver), the membrane and solver
  (per vertex), the inside-node lists, and the interpreter with its libraries;
- transient, on top of it at one moment: writing a checkpoint (a float64 copy of the
  populations), switching a flow's far field on or off (``Fluid.add_velocity`` works on float64
  copies of the populations) or writing a fluid snapshot. The run needs resident + the largest.

The step count is a range: at most what the protocol's time limits allow, and as expected the
time the model of rbcflow.driver.duration gives each phase (the cell's viscoelastic response,
its bending mode, the flow's own time 1/gdot and the criteria), turned into steps at the run's
time acceleration, fixed or adaptive. It is an estimate, within a factor 1.5 on the measured
points it was checked on (docs/study.md); a relaxation that stalls, or a criterion that needs
more samples, ends elsewhere between the two. The wall time is the measured wall time per step
of the run itself times these counts (``Runner`` measures it on its first steps).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rbcflow.config import RunConfig
from rbcflow.driver.duration import estimate_steps
from rbcflow.errors import ConfigError
from rbcflow.formatting import duration, mebibytes
from rbcflow.solver.checks import response_time
from rbcflow.solver.loads import make_load
from rbcflow.solver.loads.base import Box, Load
from rbcflow.solver.units import LatticeUnits

MIB = 2**20
Q = 19
ITEMSIZE = {"fp64": 8, "fp32": 4}
F64 = 8
# Cell volume and area for the inside-node lists (MODEL.md: 94 um^3 and 134 um^2 at r = 3.91 um;
# both scale with r^3 and r^2).
CELL_VOLUME_PER_R3 = 94.1e-18 / (3.91e-6) ** 3
# Membrane and solver, per mesh vertex: the solver's positions, spread positions, forces,
# external forces and velocities (5 x 3 float64), its support block (3 int64 + 12 float64),
# the membrane's per-triangle reference, work and viscous-state arrays and per-edge bending data
# (2 triangles and 3 edges per vertex) and the Python copies of the mesh. The R = 64, n = 64 run
# (40 962 vertices) peaks at 3.07 GiB resident after set-up, about 45 MiB above its lattice and
# interpreter, ~1.1 KiB per vertex; taken as 1.5 KiB. At R = 64 it is 2 % of the lattice.
MEMBRANE_BYTES_PER_VERTEX = 1536
# Fluid.add_velocity (the instant far field of shear and four-roll runs): the float64
# populations, c.u and c.v (19 float64 per node each) and numpy's temporaries of the update
# (up to five more), plus rho, u, v, du and u^2, v^2. Measured with tracemalloc on a 60 x 40 x 50
# lattice: 1136 bytes per node; this is 8 x 19 + 10 float64 per node = 1296.
FAR_FIELD_BYTES_PER_NODE = (8 * Q + 10) * F64
# A fluid snapshot: density and velocity (twice: density() and velocity() each compute both),
# the SI velocity and the encoded file buffer; measured 114 bytes per node, taken as 16 float64.
FLUID_SNAPSHOT_BYTES_PER_NODE = 16 * F64
# The interpreter with numpy, the extension, rich and matplotlib: 125 MiB measured, rounded up.
BASE_BYTES = 200 * MIB
# Cost of one coupled step in core-seconds, from its lattice nodes and membrane vertices: the
# reference machine's. Fitted (least squares) to the 69 points of the committed study
# (docs/results/results.csv: wall time over steps, R = 5 and 8, one thread per run and two runs
# at a time, as a sweep runs them). Machines differ by up to two times (rbcflow.driver.speed
# times this one: the sweep's dry run scales these by it); a run measures its own wall time per
# step on its first steps.
CORE_S_PER_NODE = 14.1e-9
CORE_S_PER_VERTEX = 0.886e-6


def padded_stride(n: int, itemsize: int) -> int:
    """The C++ lattice's distance between two direction arrays (cpp/lattice/lattice_storage.cpp,
    padded_stride_t: n padded so that it is 192 bytes beyond a multiple of a 4 KiB page)."""
    page, shift = 4096 // itemsize, 192 // itemsize
    return n + (shift - n) % page


def storage_positions(shape: tuple[int, int, int], itemsize: int) -> int:
    """Positions per direction array in the C++ lattice (cpp/lattice/lattice.hpp): every z line
    after a ghost node that it shares with the line before, one 64-byte vector of slack before
    and after, padded."""
    nx, ny, nz = shape
    vec = 64 // itemsize
    return padded_stride(vec + nx * ny * (nz + 1) + vec, itemsize)


@dataclass
class RunEstimate:
    shape: tuple[int, int, int]
    nodes: int
    precision: str
    vertices: int
    memory_mib: dict[str, float]  # resident parts, "transient" (largest) and "total"
    machine_memory_mib: float
    machine_memory_source: str
    dt_s: float
    sample_steps: int
    t_cell_s: float
    steps_expected: int
    steps_max: int
    durations: dict[str, float] = field(default_factory=dict)  # PhaseDurations, s
    time_acceleration: str = ""  # "6", or "auto in [1, 200]"
    acceleration_span: tuple[float, float] = (math.nan, math.nan)  # the a the estimate ran at
    wall: dict[str, Any] = field(default_factory=dict)  # filled once steps were timed

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["shape"] = list(self.shape)
        d["acceleration_span"] = list(self.acceleration_span)
        d["note"] = (
            "estimate: steps_expected from the model's phase durations (rbcflow.driver.duration: "
            "viscoelastic response, bending mode, the flow's 1/gdot; at least 20 samples each) "
            "at the run's time acceleration, steps_max from the protocol's time limits; wall "
            "from the measured wall time per step"
        )
        return d

    def describe(self) -> str:
        m = self.memory_mib
        nx, ny, nz = self.shape
        lines = [
            f"rbcflow: lattice {nx} x {ny} x {nz} = {self.nodes / 1e6:.3g} M nodes "
            f"({self.precision}), membrane {self.vertices} vertices",
            f"rbcflow: memory ~{mebibytes(m['total'])} (populations "
            f"{mebibytes(m['populations'])}, force {mebibytes(m['force'])}, phase "
            f"{mebibytes(m['phase'])}, membrane {mebibytes(m['membrane'])}, peak extra "
            f"{mebibytes(m['transient'])} for {m['transient_cause']}) of "
            f"{mebibytes(self.machine_memory_mib)} ({self.machine_memory_source})",
            f"rbcflow: steps (estimate): ~{self.steps_expected} expected (loading "
            f"~{duration(self.durations['loading_s'])}, relaxation "
            f"~{duration(self.durations['relaxation_s'])} of physical time; t_cell = "
            f"{self.t_cell_s:.3g} s), at most {self.steps_max} (time limits); {self._dt_text()}",
        ]
        return "\n".join(lines)

    def _dt_text(self) -> str:
        lo, hi = self.acceleration_span
        if self.time_acceleration.startswith("auto"):
            return (
                f"time acceleration {self.time_acceleration}, expected {lo:g} to {hi:g}; dt = "
                f"{self.dt_s:.3g} s and {self.sample_steps} steps per sample at the start"
            )
        return f"dt = {self.dt_s:.3g} s, {self.sample_steps} steps per sample"

    @property
    def core_s_per_step(self) -> float:
        """Core-seconds of one coupled step, from the node and vertex counts (CORE_S_PER_*)."""
        return CORE_S_PER_NODE * self.nodes + CORE_S_PER_VERTEX * self.vertices

    @property
    def core_s_expected(self) -> float:
        return self.steps_expected * self.core_s_per_step

    @property
    def core_s_max(self) -> float:
        return self.steps_max * self.core_s_per_step

    def set_wall(self, per_step_s: float, timed_steps: int) -> None:
        self.wall = {
            "per_step_s": per_step_s,
            "timed_steps": timed_steps,
            "expected_s": per_step_s * self.steps_expected,
            "max_s": per_step_s * self.steps_max,
        }

    def describe_wall(self) -> str:
        w = self.wall
        return (
            f"rbcflow: wall time (estimate, {w['per_step_s']:.3g} s per step measured over "
            f"{w['timed_steps']} steps): ~{duration(w['expected_s'])} expected, at most "
            f"{duration(w['max_s'])}"
        )


def _overrides(load: Load, method: str) -> bool:
    # whether the load has a body force / far field, without computing the (box-sized) field
    return getattr(type(load), method) is not getattr(Load, method)


def estimate_run(cfg: RunConfig) -> RunEstimate:
    """Lattice, memory and step count of a run, from its configuration alone."""
    num = cfg.numerics
    u = LatticeUnits.from_config(cfg)
    box = Box.from_size(cfg.box.size, u.dx)
    nx, ny, nz = box.shape
    n = nx * ny * nz
    item = ITEMSIZE[num.precision]
    stride = storage_positions((nx, ny, nz), item)
    f = num.mesh_frequency
    vertices = 10 * f * f + 2  # icosphere of frequency f
    load = make_load(cfg.setup, cfg.load.strength, cfg.fluid.mu_out, cfg.load.fraction)
    inside = CELL_VOLUME_PER_R3 * num.radius_lattice**3
    parts = {
        "populations": Q * stride * item,
        "force": 3 * n * item,
        "phase": n,
        "body_force": 3 * n * F64 if _overrides(load, "body_force") else 0,
        "membrane": MEMBRANE_BYTES_PER_VERTEX * vertices + 2 * 8 * inside,
        "interpreter": BASE_BYTES,
    }
    transients = {"a checkpoint": Q * padded_stride(n, item) * F64}
    if cfg.load.far_field == "instant" and _overrides(load, "far_field_velocity"):
        transients["the far-field switch"] = FAR_FIELD_BYTES_PER_NODE * n
    if cfg.output.fluid_output == "volume":
        transients["a fluid snapshot"] = FLUID_SNAPSHOT_BYTES_PER_NODE * n
    cause, extra = max(transients.items(), key=lambda kv: kv[1])
    mem: dict[str, Any] = {k: v / MIB for k, v in parts.items()}
    mem["transient"] = extra / MIB
    mem["transient_cause"] = cause
    mem["checkpoint"] = transients["a checkpoint"] / MIB
    mem["total"] = (sum(parts.values()) + extra) / MIB
    machine, source = machine_memory()

    steps = estimate_steps(cfg, u, box, load)
    return RunEstimate(
        shape=(nx, ny, nz),
        nodes=n,
        precision=num.precision,
        vertices=vertices,
        memory_mib=mem,
        machine_memory_mib=machine / MIB,
        machine_memory_source=source,
        dt_s=steps.dt_s,
        sample_steps=steps.sample_steps,
        t_cell_s=response_time(cfg),
        steps_expected=steps.expected,
        steps_max=steps.max,
        durations=steps.durations.to_dict(),
        time_acceleration=steps.time_acceleration,
        acceleration_span=steps.acceleration_span,
    )


def check_memory(est: RunEstimate, cfg: RunConfig) -> None:
    """Refuse (ConfigError) a run that needs more memory than the machine has."""
    need, have = est.memory_mib["total"], est.machine_memory_mib
    if need > have:
        raise ConfigError(
            "numerics.radius_lattice",
            cfg.numerics.radius_lattice,
            f"the run needs about {need:.0f} MiB ({est.nodes / 1e6:.3g} M nodes, "
            f"{cfg.numerics.precision}; resident {need - est.memory_mib['transient']:.0f} MiB "
            f"plus {est.memory_mib['transient']:.0f} MiB for "
            f"{est.memory_mib['transient_cause']}), more than this machine's {have:.0f} MiB "
            f"({est.machine_memory_source}); lower numerics.radius_lattice or box.size"
            + ("" if cfg.numerics.precision == "fp32" else ", or use numerics.precision = fp32"),
        )


def machine_memory() -> tuple[int, str]:
    """(bytes, what they are): the memory this process can have at most.

    The physical memory (sysconf), or the cgroup limit of the container where that is lower: a
    run beyond either is killed or thrashes whatever else runs. Not MemAvailable: it moves with
    what other processes do, so the same run on the same machine would be refused or accepted
    by chance; a run above it is told so (``available_memory``) but not refused.
    """
    total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    best, source = total, "physical memory"
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < best:
            best, source = int(text), f"cgroup limit, {path}"
    return best, source


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is no /proc/meminfo)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
