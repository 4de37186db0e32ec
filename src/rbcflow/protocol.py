"""The loading/relaxation protocol (MODEL.md section 8) as a deterministic state machine.

The simulation advances in blocks of ``sample_steps`` lattice steps; after each block one sample
of the shape observables is recorded and the phase criteria are checked. A block may be run as
several C++ calls (``Protocol.advance(max_steps)``, so that a signal is seen within a fraction of
a second even where one block takes minutes); the steps already done in the current block are
part of the state (``ProtocolState.block_steps_done``), so a checkpoint may be taken between any
two calls. Samples and phase switches happen only at block boundaries, and the C++ state does not
depend on how a block was split, so a run resumed from a checkpoint repeats the uninterrupted run
step for step.

Criteria (documented in docs/protocol.md):
- loading is steady when the relative drift of D is small on the run's own time scale,
  |dD/dt| t / D < steady_tolerance, with dD/dt the least-squares slope over the last window
  (a fifth of the elapsed loading time, and for shear at least one period of the D
  oscillation, 2 pi / gdot); for shear, additionally the oscillation (max - min) / (2 mean)
  over that window must be below oscillation_tolerance. D_av is the mean D over the final window.
- relaxation has decayed when D / D_av < relax_threshold, or when D stopped changing,
  |dD/dt| t / D_av < steady_tolerance (a rest shape whose D is not exactly zero).
- either phase also ends at its maximum time; the summary then flags it as not converged. A
  loading stopped so takes D_av from the last sample (shear: the mean over the last fifth of the
  phase), not from the steady window, which can reach back into the rise from rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MIN_SAMPLES = 20  # no phase decision on fewer samples than this
WINDOW_FRACTION = 0.2


@dataclass
class PhaseResult:
    converged: bool
    reason: str
    duration_s: float


@dataclass
class ProtocolState:
    phase: str = "loading"  # loading | relaxation | done
    release_time_s: float | None = None
    D_av: float | None = None
    oscillation: float | None = None
    loading: PhaseResult | None = None
    relaxation: PhaseResult | None = None
    samples: list[dict[str, Any]] = field(default_factory=list)
    # lattice steps of the current block already run (a checkpoint taken between two C++ calls
    # of one block); the block's sample comes when it reaches sample_steps
    block_steps_done: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase": self.phase,
            "release_time_s": self.release_time_s,
            "D_av": self.D_av,
            "oscillation": self.oscillation,
            "loading": None if self.loading is None else vars(self.loading),
            "relaxation": None if self.relaxation is None else vars(self.relaxation),
            "block_steps_done": self.block_steps_done,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], samples: list[dict[str, Any]]) -> ProtocolState:
        s = cls(
            phase=d["phase"],
            release_time_s=d["release_time_s"],
            D_av=d["D_av"],
            oscillation=d["oscillation"],
            samples=samples,
            # checkpoints written before blocks could be split were all taken at a boundary
            block_steps_done=int(d.get("block_steps_done", 0)),
        )
        s.loading = None if d["loading"] is None else PhaseResult(**d["loading"])
        s.relaxation = None if d["relaxation"] is None else PhaseResult(**d["relaxation"])
        return s


@dataclass(frozen=True)
class Criteria:
    steady_tolerance: float
    oscillation_tolerance: float
    relax_threshold: float
    max_load_time: float
    max_relax_time: float
    min_window_s: float  # shear: one period of the D oscillation, 2 pi / gdot; else 5 samples

    @classmethod
    def for_run(cls, cfg: Any, sample_interval_s: float) -> Criteria:
        p = cfg.protocol
        min_window = sample_interval_s * 5
        if cfg.setup == "shear" and cfg.load.strength > 0:
            # The membrane tank-treads at about gdot/2 and the biconcave rest shape passes two
            # rims per turn, so D oscillates with period about 2 pi / gdot: average over one.
            min_window = max(min_window, 2 * math.pi / cfg.load.strength)
        return cls(
            p.steady_tolerance,
            p.oscillation_tolerance,
            p.relax_threshold,
            p.max_load_time,
            p.max_relax_time,
            min_window,
        )


def _window(t: np.ndarray, t_phase: float, min_window: float) -> np.ndarray:
    width = max(WINDOW_FRACTION * t_phase, min_window)
    return t >= t[-1] - width


def relative_drift(t: np.ndarray, d: np.ndarray, scale: float, min_window: float) -> float:
    """|dD/dt| * t_phase / scale, with the slope fitted over the last window."""
    t_phase = t[-1] - t[0]
    sel = _window(t, t_phase, min_window)
    if sel.sum() < 3 or t_phase <= 0 or scale <= 0:
        return math.inf
    slope = np.polyfit(t[sel] - t[sel][0], d[sel], 1)[0]
    return abs(slope) * t_phase / scale


def check_loading(
    t: np.ndarray, d: np.ndarray, crit: Criteria, oscillating: bool
) -> tuple[bool, float, float]:
    """(steady?, D_av estimate, oscillation amplitude) for the loading samples so far."""
    t_phase = t[-1] - t[0]
    if len(t) < MIN_SAMPLES or t_phase < 2 * crit.min_window_s:
        return False, math.nan, math.nan
    sel = _window(t, t_phase, crit.min_window_s)
    mean = float(d[sel].mean())
    osc = float((d[sel].max() - d[sel].min()) / (2 * mean)) if mean > 0 else math.inf
    drift = relative_drift(t, d, mean, crit.min_window_s)
    steady = drift < crit.steady_tolerance and mean > 0
    if oscillating:
        steady = steady and osc < crit.oscillation_tolerance
    return steady, mean, osc


def timed_out_average(t: np.ndarray, d: np.ndarray, oscillating: bool) -> tuple[float, float]:
    """(D_av, oscillation) of a loading stopped by max_load_time before it was steady.

    D_av is the loaded D, D(0) of the relaxation (MODEL.md section 8). A mean over the steady
    window (which for shear spans at least one D-oscillation period, often longer than the
    whole phase) would average in the rise from D = 0 and put D_av far below the D the cell is
    released from, so that D/D_av starts well above 1 and the relaxation fit fails. Without
    oscillation the last sample is the best estimate; with it, the mean over the last fifth
    of the phase only.
    """
    sel = t >= t[-1] - WINDOW_FRACTION * (t[-1] - t[0])
    mean = float(d[sel].mean())
    osc = float((d[sel].max() - d[sel].min()) / (2 * mean)) if mean > 0 else math.inf
    return (mean if oscillating else float(d[-1])), osc


def check_relaxation(t: np.ndarray, d: np.ndarray, d_av: float, crit: Criteria) -> bool:
    if len(t) < MIN_SAMPLES:
        return False
    if d[-1] / d_av < crit.relax_threshold:
        return True
    return relative_drift(t, d, d_av, crit.min_window_s) < crit.steady_tolerance


class Protocol:
    """Drives a Simulation through loading and relaxation, sample by sample."""

    def __init__(self, sim: Any, sample_steps: int, crit: Criteria, state: ProtocolState | None):
        self.sim = sim
        self.sample_steps = int(sample_steps)
        self.crit = crit
        self.state = state if state is not None else ProtocolState()
        self.oscillating = sim.cfg.setup == "shear"
        # a fresh run switches the load on now; a resumed one only restores it
        fresh = not self.state.samples
        if self.state.phase == "loading":
            sim.set_load(True, switch=fresh)
        else:
            sim.set_load(False)
        # per-phase (t, D) columns, kept alongside the sample rows so that each check costs
        # O(samples) in numpy, not in Python
        self._columns: dict[str, tuple[list[float], list[float]]] = {
            "loading": ([], []),
            "relaxation": ([], []),
        }
        for row in self.state.samples:
            self._add_column(row)
        if not self.state.samples:
            self._record()

    @property
    def done(self) -> bool:
        return self.state.phase == "done"

    def _add_column(self, row: dict[str, Any]) -> None:
        t, d = self._columns[row["phase"]]
        t.append(row["time_s"])
        d.append(row["D"])

    def _append(self, row: dict[str, Any]) -> None:
        self.state.samples.append(row)
        self._add_column(row)

    def _record(self) -> dict[str, Any]:
        obs = self.sim.observables()
        row = {"time_s": self.sim.time_s, "phase": self.state.phase, **obs}
        self._append(row)
        return row

    def phase_arrays(self, phase: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, D) of the samples of one phase so far."""
        t, d = self._columns[phase]
        return np.asarray(t), np.asarray(d)

    def advance(self, max_steps: int | None = None) -> dict[str, Any] | None:
        """Run the rest of the current block of lattice steps, or at most ``max_steps`` of them
        (>= 1) in one C++ call. When the block is complete: one sample and the phase checks, and
        the sample is returned; otherwise None (the block goes on at the next call)."""
        if self.done:
            raise RuntimeError("protocol already finished")
        st = self.state
        n = self.sample_steps - st.block_steps_done
        if max_steps is not None:
            n = min(n, max(1, int(max_steps)))
        self.sim.advance(n)
        st.block_steps_done += n
        if st.block_steps_done < self.sample_steps:
            return None
        st.block_steps_done = 0
        row = self._record()
        st, crit = self.state, self.crit
        if st.phase == "loading":
            t, d = self.phase_arrays("loading")
            steady, mean, osc = check_loading(t, d, crit, self.oscillating)
            timed_out = t[-1] - t[0] >= crit.max_load_time
            if steady or timed_out:
                if not steady:
                    mean, osc = timed_out_average(t, d, self.oscillating)
                st.D_av, st.oscillation = mean, osc
                st.loading = PhaseResult(steady, "steady" if steady else "max_load_time", t[-1])
                st.release_time_s = float(t[-1])
                st.phase = "relaxation"
                self.sim.set_load(False, switch=True)
                # the last loading sample is also the first relaxation sample (t = 0, D = D_av)
                self._append({**row, "phase": "relaxation"})
        elif st.phase == "relaxation":
            t, d = self.phase_arrays("relaxation")
            decayed = check_relaxation(t, d, st.D_av or math.nan, crit)
            timed_out = t[-1] - t[0] >= crit.max_relax_time
            if decayed or timed_out:
                st.relaxation = PhaseResult(
                    decayed, "decayed" if decayed else "max_relax_time", t[-1] - t[0]
                )
                st.phase = "done"
        return row
