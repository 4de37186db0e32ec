"""How long a run's two phases last, in physical time and in lattice steps, before it starts.

The protocol ends each phase by a criterion on D(t) (rbcflow.driver.protocol), so a phase lasts
as long as the slowest mode of the cell and the flow that still shows in D. Four time scales make
the model (docs/study.md, "What a point costs"):

- the viscoelastic response tau = (C_FLUID mu_out r + C_MEMBRANE mu_m) / G, the time of the
  fitted t_R (G the law's small-strain shear modulus; C_FLUID ~ 5 counts the cytoplasm's five
  times higher viscosity and the flow around the cell). In the four-roll mill the loading is
  driven faster, 1 / tau_L = 1 / tau + FOURROLL_LOADING_RATE gdot (the fitted t_L shrinks so);
- the bending mode t_b = mu_out r^3 / kB (0.36 s for the paper's cell): the slow settling of the
  shape after the fast response. It shows in D only at small strain eps = k sigma r / G (k per
  load, STRAIN_PER_SIGMA), for BENDING_LOADING or BENDING_RELAXATION t_b / (1 + (eps /
  BENDING_STRAIN)^BENDING_POWER), the relaxation's shorter at a finer lattice (R_FIT / R);
- the flow's own time 1/gdot: a sheared cell takes SHEAR_TURNS / gdot to orient and settle into
  tank-treading, a four-roll cell FOURROLL_TURNS / gdot;
- and the criteria: the loading is steady after ~LOADING_TIMES tau_L, the relaxation has decayed
  below protocol.relax_threshold after ln(1 / relax_threshold) tau.

Each phase lasts the longest of those that apply, within its time limit. The constants were
fitted (least squares in log T) to the 69 measured points of the committed study
(docs/results/results.csv: 3 loads, mu_m = 0 to 3.18e-7 N s/m, kS = 5.3e-6 to 1.6e-4 N/m, fixed
a from 5 to 60; the total of both phases) and to the phases of adaptive and fixed-a runs at
R = 5 and 8 (benchmarks/adaptive_acceleration.py, the mu_m = 0 points of
examples/paper-quick.toml); benchmarks/cost_model.py prints the comparison of the steps.

The steps follow from the phase durations and the time acceleration: at a fixed a, T / (a dt1)
with dt1 the step at a = 1; at an adaptive a, the controller (rbcflow.driver.acceleration) is
replayed on the model's D(t): each phase starts at the switch choice, and a then follows the
time scale D / (dD/dt) of a single-exponential response: tau (e^(t/tau) - 1) for the approach
of the loading (t itself at first), capped by the flow's 1/gdot while it is on; tau in the
relaxation (a decay measured against its own size shows its time constant), growing towards
the time constant of its slowest mode; a grows at most one grid step per sample.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rbcflow.config import RunConfig
from rbcflow.driver.acceleration import MEASURE_SAMPLES, TIME_SCALE_MARGIN
from rbcflow.driver.protocol import MIN_SAMPLES
from rbcflow.solver.acceleration import AccelerationLimits, grid_above
from rbcflow.solver.checks import acceleration_limits, shear_modulus
from rbcflow.solver.loads.base import Box, Load
from rbcflow.solver.shapes import rbc_mesh
from rbcflow.solver.units import LatticeUnits

# Fitted to the measured runs (see the module docstring and benchmarks/cost_model.py).
C_FLUID = 4.88
C_MEMBRANE = 1.04
LOADING_TIMES = 6.95
BENDING_LOADING = 0.472
BENDING_RELAXATION = 0.790
BENDING_STRAIN = 0.472
BENDING_POWER = 0.822
# sigma r / G of each load in units of the stretching's: the paper's sigma is the force over the
# pulled patch for stretching, mu_out gdot or 2 mu_out gdot in the flows, which strain the whole
# cell at a far smaller stress
STRAIN_PER_SIGMA = {"stretch": 1.0, "shear": 6.70, "fourroll": 35.2}
# The relaxation's slow tail shortens with the resolution: R = 5 -> 8 took it to 0.63, 0.39,
# 0.32 and 0.82 of its length (stretching 5 pN, shear 10 and 1.23 1/s, four-roll 10 1/s, all
# mu_m = 0; benchmarks/adaptive_acceleration.py): taken as R_FIT / R, the constants above being
# fitted at R = 5
R_FIT = 5.0
SHEAR_TURNS = 2.08
FOURROLL_TURNS = 0.313
FOURROLL_LOADING_RATE = 0.289


@dataclass(frozen=True)
class PhaseDurations:
    """The model's time scales and phase durations of one run (s)."""

    tau_s: float  # viscoelastic response (t_R)
    tau_load_s: float  # the loading's response (t_L)
    bending_s: float  # how long the bending mode shows in D
    flow_s: float  # the flow's settling time (0 for stretching)
    loading_s: float
    relaxation_s: float
    decay_times: float  # ln(1 / relax_threshold): the relaxation's length in its time constants

    @property
    def relaxation_time_constant_s(self) -> float:
        """The time constant of the relaxation's slowest mode that shows: its length over the
        number of time constants the threshold takes."""
        return self.relaxation_s / self.decay_times

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def phase_durations(cfg: RunConfig, sigma_Pa: float) -> PhaseDurations:
    """The model's durations of the loading and the relaxation (physical seconds)."""
    cell, p = cfg.cell, cfg.protocol
    G = shear_modulus(cfg)
    tau = (C_FLUID * cfg.fluid.mu_out * cell.radius + C_MEMBRANE * cell.mu_m) / G
    gdot = cfg.load.strength if cfg.setup in ("shear", "fourroll") else 0.0
    tau_load = tau
    flow = 0.0
    if cfg.setup == "shear" and gdot > 0:
        flow = SHEAR_TURNS / gdot
    elif cfg.setup == "fourroll" and gdot > 0:
        tau_load = 1.0 / (1.0 / tau + FOURROLL_LOADING_RATE * gdot)
        flow = FOURROLL_TURNS / gdot
    eps = STRAIN_PER_SIGMA[cfg.setup] * abs(sigma_Pa) * cell.radius / G
    t_b = cfg.fluid.mu_out * cell.radius**3 / cell.kB if cell.kB > 0 else 0.0
    shows = t_b / (1.0 + (eps / BENDING_STRAIN) ** BENDING_POWER)
    decay_times = math.log(1.0 / p.relax_threshold) if 0 < p.relax_threshold < 1 else 5.0
    loading = min(p.max_load_time, max(LOADING_TIMES * tau_load, BENDING_LOADING * shows, flow))
    bending = BENDING_RELAXATION * shows * min(1.0, R_FIT / cfg.numerics.radius_lattice)
    relaxation = min(p.max_relax_time, max(decay_times * tau, bending))
    return PhaseDurations(tau, tau_load, bending, flow, loading, relaxation, decay_times)


def _blocks(seconds: float, block_s: float, min_blocks: int) -> int:
    return max(min_blocks, math.ceil(seconds / block_s - 1e-9))


def steps_fixed(seconds: float, block_s: float, sample_steps: int, min_blocks: int) -> int:
    """Steps of a phase at a fixed a: whole blocks of sample_steps."""
    return _blocks(seconds, block_s, min_blocks) * sample_steps


def steps_adaptive(
    seconds: float,
    tau_s: float,
    flow_on: bool,
    limits: AccelerationLimits,
    block_s: float,
    min_blocks: int,
    t_slow_s: float = math.inf,
) -> tuple[int, float, float]:
    """(steps, smallest a, largest a) of a phase at an adaptive a, the controller replayed on a
    response of time tau: the loading's approach (flow_on, whether or not the load is a flow) or
    the relaxation's decay, whose time scale grows up to t_slow, the time constant of its
    slowest mode (see the module docstring)."""
    dt1 = limits.units1.time_unit

    def t_min(t: float) -> float:
        grown = math.expm1(min(t / tau_s, 50.0))
        # loading, an approach from rest D = D_ss (1 - e^(-t/tau)): D / D' = tau (e^(t/tau) - 1);
        # relaxation, a decay D = D_av e^(-t/tau): tau, until a slower mode takes over
        if flow_on:
            return min(TIME_SCALE_MARGIN * tau_s * grown, limits.t_flow_s)
        return TIME_SCALE_MARGIN * min(tau_s * (1.0 + grown), max(tau_s, t_slow_s))

    # t_min only grows, and with it the a the bounds allow: once a has reached the a of the
    # longest time scale, every later block is stepped at it
    final = limits.choose(t_min(math.inf))
    n = _blocks(seconds, block_s, min_blocks)
    a = limits.choose(limits.switch_time_scale(flow_on))
    steps, lo, hi = 0, a, a
    for k in range(n):
        steps += math.ceil(block_s / (a * dt1) - 1e-9)
        if k + 1 < MEASURE_SAMPLES:
            continue
        if a == final:
            steps += (n - k - 1) * math.ceil(block_s / (a * dt1) - 1e-9)
            break
        target = limits.choose(t_min((k + 1) * block_s))
        a = target if target <= a else min(target, max(grid_above(a), limits.lo))
        lo, hi = min(lo, a), max(hi, a)
    return steps, lo, hi


@dataclass(frozen=True)
class StepEstimate:
    """A run's expected and largest step counts, and the time step they are counted in."""

    dt_s: float  # at the start, where a is adaptive
    sample_steps: int
    expected: int
    max: int  # every phase running to its time limit
    durations: PhaseDurations
    time_acceleration: str  # "6", or "auto in [1, 1000]"
    acceleration_span: tuple[float, float]  # the a the estimate expects


def estimate_steps(cfg: RunConfig, u: LatticeUnits, box: Box, load: Load) -> StepEstimate:
    """The steps of a run: the phase durations at its fixed a, or replayed through the
    adaptive controller (``u`` the units at a = 1 where a is adaptive)."""
    p = cfg.protocol
    block_s = p.sample_interval  # a block is sample_steps whole steps: ~ one sample interval
    mesh = rbc_mesh(
        cfg.numerics.mesh_frequency, cfg.cell.radius, (cfg.cell.C0, cfg.cell.C1, cfg.cell.C2)
    )
    tri = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
    x_rest = load.orient(np.asarray(mesh.points, dtype=np.float64))
    dur = phase_durations(cfg, float(load.sigma(x_rest, tri)))
    # no phase ends before MIN_SAMPLES samples (the first is its t = 0 sample)
    least = MIN_SAMPLES - 1
    if cfg.numerics.adaptive_acceleration:
        lim = acceleration_limits(cfg, u, box, load, x_rest, tri)
        u = u.with_acceleration(lim.start)
        sample_steps = u.steps(p.sample_interval)
        slow_r = dur.relaxation_time_constant_s
        # every phase running to its time limit, a chosen as the controller would on the way
        steps_max = (
            steps_adaptive(p.max_load_time, dur.tau_load_s, True, lim, block_s, least)[0]
            + steps_adaptive(p.max_relax_time, dur.tau_s, False, lim, block_s, least, slow_r)[0]
        )
        n_l, lo_l, hi_l = steps_adaptive(dur.loading_s, dur.tau_load_s, True, lim, block_s, least)
        n_r, lo_r, hi_r = steps_adaptive(
            dur.relaxation_s, dur.tau_s, False, lim, block_s, least, slow_r
        )
        steps_expected = min(steps_max, n_l + n_r)
        span = (min(lo_l, lo_r), max(hi_l, hi_r))
        acc_text = f"auto in [{lim.lo:g}, {lim.hi:g}]"
    else:
        sample_steps = u.steps(p.sample_interval)
        block = sample_steps * u.time_unit
        steps_max = (_blocks(p.max_load_time, block, 1) + _blocks(p.max_relax_time, block, 1)) * (
            sample_steps
        )
        steps_expected = min(
            steps_max,
            steps_fixed(dur.loading_s, block, sample_steps, least)
            + steps_fixed(dur.relaxation_s, block, sample_steps, least),
        )
        span = (u.time_acceleration, u.time_acceleration)
        acc_text = f"{u.time_acceleration:g}"
    return StepEstimate(u.time_unit, sample_steps, steps_expected, steps_max, dur, acc_text, span)
