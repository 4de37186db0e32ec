"""The adaptive time acceleration's choice during a run (numerics.time_acceleration = "auto").

After every sample the run measures the shortest time scale on which it is changing now,

    t_min = min( |D - D_rest| / sqrt((dD/dt)^2 + (2 D dphi/dt)^2),  1 / gdot while a flow is on ),

the slopes being least-squares slopes over the phase's last MEASURE_SAMPLES samples and D their
mean (the value at the window's middle, where the slope is taken): the time
the cell's deformation would take to change by its own size at the present rate, counting its
stretching (dD/dt) and its turning (a shape of deformation D turned by dphi changes by about
2 D dphi: D e^{2 i phi} is the in-plane deformation), and the flow's own time (the membrane's
tank-treading and the flow's momentum do not show in the shape). The a that the bounds allow at
t_min (rbcflow.solver.acceleration.AccelerationLimits.choose) is then taken at once where it is
smaller than the present a, and approached one grid step (20-25 %) per sample where it is
larger, so that a fast change that the slope has not yet seen has a few samples to show
itself. Right after a switch (t = 0, the release) nothing has been measured: a starts from the
value of the cell's fastest response, the fluid-only time mu_out r / G (or 1/gdot where
shorter; AccelerationLimits.switch_time_scale), and stays there until the phase has
MEASURE_SAMPLES samples.

The choice depends only on the samples, so a resumed run (whose samples come back from the
checkpoint) makes the same choices at the same steps.
"""

from __future__ import annotations

import math

import numpy as np

from rbcflow.solver.acceleration import AccelerationLimits, grid_above

MEASURE_SAMPLES = 5
# The measured shape time counts at half its value: at the bound Re_p = 0.1 the fluid's inertia
# moves D by ~1 % of its change (docs/units.md), and a that grows with a slope taken over the
# last samples meets the bound exactly where the shape still changes; the margin keeps D(t)
# within 0.5 % of D_av of a run at a small fixed a (docs/validation.md).
TIME_SCALE_MARGIN = 0.5


def _slope(t: np.ndarray, y: np.ndarray) -> float:
    tc = t - t.mean()
    den = float(np.dot(tc, tc))
    return float(np.dot(tc, y - y.mean()) / den) if den > 0 else 0.0


class AccelerationControl:
    """Chooses a from the samples of the current phase."""

    def __init__(self, limits: AccelerationLimits):
        self.limits = limits

    def at_switch(self, load_on: bool) -> float:
        lim = self.limits
        return lim.choose(lim.switch_time_scale(load_on))

    def time_scale(
        self, t: np.ndarray, d: np.ndarray, phi: np.ndarray, d_rest: float, load_on: bool
    ) -> float | None:
        """t_min (s) measured from the phase's samples so far; None before MEASURE_SAMPLES."""
        if len(t) < MEASURE_SAMPLES:
            return None
        sel = slice(len(t) - MEASURE_SAMPLES, None)
        ts = t[sel]
        rate_d = _slope(ts, d[sel])
        rate_phi = _slope(ts, np.unwrap(phi[sel], period=math.pi))
        # D at the window's middle, where the least-squares slope is taken
        d_mid = float(d[sel].mean())
        rate = math.hypot(rate_d, 2.0 * d_mid * rate_phi)
        size = abs(d_mid - d_rest)
        t_shape = TIME_SCALE_MARGIN * size / rate if rate > 0 else math.inf
        t_flow = self.limits.t_flow_s if load_on else math.inf
        return min(t_shape, t_flow)

    def next(self, a_now: float, t_min_s: float | None, load_on: bool) -> float:
        """The a for the next block."""
        if t_min_s is None:
            return self.at_switch(load_on)
        target = self.limits.choose(t_min_s)
        if target <= a_now:
            return target
        return min(target, max(grid_above(a_now), self.limits.lo))
