"""The loading/relaxation protocol (MODEL.md section 8) as a deterministic state machine.

The simulation advances in blocks of ``sample_steps`` lattice steps; after each block one sample
of the shape observables is recorded and the phase criteria are checked. A block may be run as
several C++ calls (``Protocol.advance(max_steps)``, so that a signal is seen within a fraction of
a second even where one block takes minutes); the steps already done in the current block are
part of the state (``ProtocolState.block_steps_done``), so a checkpoint may be taken between any
two calls. Samples and phase switches happen only at block boundaries, and the C++ state does not
depend on how a block was split, so a run resumed from a checkpoint repeats the uninterrupted run
step for step.

Criteria (documented in docs/protocol.md). Every test measures D against its distance from the
rest value D_rest (D of the rest shape, the first loading sample), so that it means the same for a
large and a small deformation:
- loading is steady when D has stopped moving on the run's own time scale,
  |dD/dt| t / (D - D_rest) < steady_tolerance, with dD/dt the least-squares slope over the last
  window (a fifth of the elapsed loading time). For shear, D may also oscillate with the period
  T = 2 pi / gdot of the membrane's tank-treading; the window then spans min(T, t/2) at least and
  the oscillation's amplitude over it, bounded from the observed range V of D over a span S as
  V / (1 - cos(pi min(S/T, 1))) (exact for a sinusoid of period T seen at its least favourable
  phase; V / 2 once S >= T), must be below oscillation_tolerance x (D - D_rest). So a flat D ends
  the loading without waiting two periods, and an oscillating one still has to show that it is
  small. D_av is the mean D over the final window.
- relaxation has decayed when (D - D_rest) / (D_av - D_rest) < relax_threshold, or when D has
  stopped approaching its rest value, |dD/dt| t / (D_av - D) < steady_tolerance, the change
  compared with the distance already travelled (a cell that settles at a residual deformation).
  For an exponential decay this ratio is x / (e^x - 1), x = t / t_R: 1 at the release and below
  1e-2 only after 6.6 t_R, later than the threshold's 4.6 t_R, so it can never end a slow
  relaxation at its start.
- either phase also ends at its maximum time; the summary then flags it as not converged and
  still reports the fit. A loading stopped so takes D_av from the last sample (shear: the mean
  over the last fifth of the phase), not from the steady window, which can reach back into the
  rise from rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rbcflow.driver.acceleration import AccelerationControl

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
    # the centring's corrections (rbcflow.solver.simulation.Simulation.hold_at_reference): how
    # many, their summed length and the largest (um)
    centring: dict[str, float] = field(
        default_factory=lambda: {"corrections": 0, "total_um": 0.0, "largest_um": 0.0}
    )

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase": self.phase,
            "release_time_s": self.release_time_s,
            "D_av": self.D_av,
            "oscillation": self.oscillation,
            "loading": None if self.loading is None else vars(self.loading),
            "relaxation": None if self.relaxation is None else vars(self.relaxation),
            "block_steps_done": self.block_steps_done,
            "centring": dict(self.centring),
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
        if "centring" in d:
            s.centring = dict(d["centring"])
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
    min_window_s: float  # shortest window: five samples
    oscillation_period_s: float = 0.0  # shear: period of the D oscillation, 2 pi / gdot; else 0

    @classmethod
    def for_run(cls, cfg: Any, sample_interval_s: float) -> Criteria:
        p = cfg.protocol
        period = 0.0
        if cfg.setup == "shear" and cfg.load.strength > 0:
            # The membrane tank-treads at about gdot/2 and the biconcave rest shape passes two
            # rims per turn, so D oscillates with period about 2 pi / gdot.
            period = 2 * math.pi / cfg.load.strength
        return cls(
            p.steady_tolerance,
            p.oscillation_tolerance,
            p.relax_threshold,
            p.max_load_time,
            p.max_relax_time,
            sample_interval_s * 5,
            period,
        )


def _window(t: np.ndarray, width: float) -> np.ndarray:
    return t >= t[-1] - width


def _slope(t: np.ndarray, d: np.ndarray) -> float:
    # the least-squares line's slope in closed form: 12-25 times cheaper than polyfit's SVD
    # (measured at 50-5000 points), and the check runs after every sample
    tc = t - t.mean()
    return float(np.dot(tc, d - d.mean()) / np.dot(tc, tc))


class _Column:
    """A growing float64 column with an O(1) amortised append and a view of what it holds."""

    def __init__(self) -> None:
        self._data = np.empty(1024)
        self._n = 0

    def append(self, value: float) -> None:
        if self._n == len(self._data):
            self._data = np.concatenate([self._data, np.empty(len(self._data))])
        self._data[self._n] = value
        self._n += 1

    def view(self) -> np.ndarray:
        return self._data[: self._n]


def oscillation_bound(span: float, d_range: float, period: float) -> float:
    """Largest amplitude of a sinusoid of ``period`` whose range over ``span`` is ``d_range``.

    A sinusoid A sin(2 pi t / T) varies least over a span S < T when S is centred on an
    extremum, by A (1 - cos(pi S / T)); any longer span shows its full range 2 A.
    """
    cover = math.pi * min(span / period, 1.0)
    spread = 1.0 - math.cos(cover)
    return d_range / spread if spread > 0 else math.inf


def check_loading(
    t: np.ndarray, d: np.ndarray, crit: Criteria, oscillating: bool, d_rest: float = 0.0
) -> tuple[bool, float, float]:
    """(steady?, D_av estimate, relative oscillation amplitude) for the loading samples so far."""
    t_phase = t[-1] - t[0]
    if len(t) < MIN_SAMPLES or t_phase <= 0:
        return False, math.nan, math.nan
    width = max(WINDOW_FRACTION * t_phase, crit.min_window_s)
    period = crit.oscillation_period_s if oscillating else 0.0
    if period > 0:
        width = max(width, min(period, 0.5 * t_phase))
    sel = _window(t, width)
    mean = float(d[sel].mean())
    distance = mean - d_rest
    if sel.sum() < 3 or not distance > 0:
        return False, mean, math.inf
    d_range = float(d[sel].max() - d[sel].min())
    if period > 0:
        span = float(t[sel][-1] - t[sel][0])
        osc = oscillation_bound(span, d_range, period) / distance
    else:
        osc = 0.5 * d_range / distance
    drift = abs(_slope(t[sel], d[sel])) * t_phase / distance
    steady = drift < crit.steady_tolerance
    if period > 0:
        steady = steady and osc < crit.oscillation_tolerance
    return steady, mean, osc


def timed_out_average(t: np.ndarray, d: np.ndarray, oscillating: bool) -> tuple[float, float]:
    """(D_av, oscillation) of a loading stopped by max_load_time before it was steady.

    D_av is the loaded D, D(0) of the relaxation (MODEL.md section 8). A mean over a long
    window would average in the rise from D = 0 and put D_av below the D the cell is released
    from, so that D/D_av starts above 1 and the relaxation fit suffers. Without oscillation the
    last sample is the best estimate; with it, the mean over the last fifth of the phase only.
    """
    sel = t >= t[-1] - WINDOW_FRACTION * (t[-1] - t[0])
    mean = float(d[sel].mean())
    osc = float((d[sel].max() - d[sel].min()) / (2 * mean)) if mean > 0 else math.inf
    return (mean if oscillating else float(d[-1])), osc


def check_relaxation(
    t: np.ndarray, d: np.ndarray, d_av: float, crit: Criteria, d_rest: float = 0.0
) -> str | None:
    """How the relaxation ended: "decayed", "stalled" (settled at a residual deformation), or
    None while it still relaxes."""
    if len(t) < MIN_SAMPLES:
        return None
    if (d[-1] - d_rest) / (d_av - d_rest) < crit.relax_threshold:
        return "decayed"
    t_phase = t[-1] - t[0]
    sel = _window(t, max(WINDOW_FRACTION * t_phase, crit.min_window_s))
    travelled = d_av - float(d[sel].mean())
    if sel.sum() < 3 or not travelled > 0:
        return None
    drift = abs(_slope(t[sel], d[sel])) * t_phase / travelled
    return "stalled" if drift < crit.steady_tolerance else None


class Protocol:
    """Drives a Simulation through loading and relaxation, sample by sample."""

    def __init__(
        self,
        sim: Any,
        sample_steps: int,
        crit: Criteria,
        state: ProtocolState | None,
        control: AccelerationControl | None = None,
    ):
        self.sim = sim
        self.crit = crit
        self.state = state if state is not None else ProtocolState()
        # an adaptive a: the block length follows a (the sample interval stays what it is)
        self.control = control
        self.sample_steps = int(sample_steps)
        if control is not None:
            self.sample_interval_s = float(sim.cfg.protocol.sample_interval)
            self.sample_steps = self._steps_per_sample()
        self.oscillating = sim.cfg.setup == "shear"
        # a fresh run switches the load on now; a resumed one only restores it
        fresh = not self.state.samples
        if self.state.phase == "loading":
            sim.set_load(True, switch=fresh)
        else:
            sim.set_load(False)
        # per-phase (t, D) columns, kept alongside the sample rows so that each check is a few
        # numpy operations on views, without converting the rows again
        self._columns: dict[str, tuple[_Column, _Column, _Column]] = {
            "loading": (_Column(), _Column(), _Column()),
            "relaxation": (_Column(), _Column(), _Column()),
        }
        for row in self.state.samples:
            self._add_column(row)
        if not self.state.samples:
            self._record()

    @property
    def d_rest(self) -> float:
        """D of the rest shape: the first loading sample (t = 0, before the load acts)."""
        return float(self._columns["loading"][1].view()[0])

    @property
    def done(self) -> bool:
        return self.state.phase == "done"

    def _steps_per_sample(self) -> int:
        return int(self.sim.units.steps(self.sample_interval_s))

    def _add_column(self, row: dict[str, Any]) -> None:
        t, d, phi = self._columns[row["phase"]]
        t.append(row["time_s"])
        d.append(row["D"])
        phi.append(row.get("phi_rad", 0.0))

    def _append(self, row: dict[str, Any]) -> None:
        self.state.samples.append(row)
        self._add_column(row)

    def _record(self) -> dict[str, Any]:
        obs = self.sim.observables()
        row = {
            "time_s": self.sim.time_s,
            "step": getattr(self.sim, "steps", 0),
            "phase": self.state.phase,
            **obs,
            "time_acceleration": getattr(self.sim, "time_acceleration", 1.0),
        }
        self._append(row)
        return row

    def _hold(self, row: dict[str, Any]) -> None:
        """Put the cell back on its load's reference point where the centring is on (the
        sample just recorded keeps the offset it had: the time series shows the drift)."""
        if not getattr(self.sim, "centring", False):  # a stand-in simulation has none
            return
        moved = self.sim.hold_at_reference(row)
        if moved:
            c = self.state.centring
            c["corrections"] += 1
            c["total_um"] += moved
            c["largest_um"] = max(c["largest_um"], moved)

    def phase_arrays(self, phase: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, D) of the samples of one phase so far."""
        t, d, _ = self._columns[phase]
        return t.view(), d.view()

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
        phase_before = st.phase
        row = self._record()
        self._hold(row)
        st, crit = self.state, self.crit
        if st.phase == "loading":
            t, d = self.phase_arrays("loading")
            steady, mean, osc = check_loading(t, d, crit, self.oscillating, self.d_rest)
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
            ended = check_relaxation(t, d, st.D_av or math.nan, crit, self.d_rest)
            timed_out = t[-1] - t[0] >= crit.max_relax_time
            if ended or timed_out:
                st.relaxation = PhaseResult(
                    ended is not None, ended or "max_relax_time", t[-1] - t[0]
                )
                st.phase = "done"
        if self.control is not None and not self.done:
            self._adapt(phase_before)
        return row

    def _adapt(self, phase_before: str) -> None:
        """The adaptive a for the next block (rbcflow.driver.acceleration)."""
        st, sim = self.state, self.sim
        load_on = st.phase == "loading"
        a_now = sim.units.time_acceleration
        if st.phase != phase_before:
            a = self.control.at_switch(load_on)
        else:
            t, d, phi = (c.view() for c in self._columns[st.phase])
            a = self.control.next(
                a_now, self.control.time_scale(t, d, phi, self.d_rest, load_on), load_on
            )
        if a != a_now:
            sim.change_time_acceleration(a)
            self.sample_steps = self._steps_per_sample()
