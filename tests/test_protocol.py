"""The protocol's criteria on a stand-in simulation whose D(t) is known exactly."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from rbcflow.protocol import Criteria, Protocol

T_L, T_R, D_AV = 2e-3, 3e-3, 0.3


class FakeSim:
    """D(t) = D_av (1 - exp(-t/t_L)) while loaded, D_rel exp(-(t - t_0)/t_R) after release."""

    def __init__(self, setup="stretch", dt=1e-5, oscillation=0.0, period=1e-3):
        self.cfg = SimpleNamespace(setup=setup, load=SimpleNamespace(strength=1.0))
        self.dt, self.steps, self.on = dt, 0, False
        self.release, self.d_release = None, None
        self.oscillation, self.period = oscillation, period

    @property
    def time_s(self):
        return self.steps * self.dt

    def set_load(self, on, switch=False):
        if self.on and not on:
            self.release, self.d_release = self.time_s, self._d()
        self.on = on

    def advance(self, n):
        self.steps += n

    def _d(self):
        t = self.time_s
        if self.release is None:
            osc = self.oscillation * math.exp(-t / T_L) * math.cos(2 * math.pi * t / self.period)
            return D_AV * (1 - math.exp(-t / T_L) * (1 + osc))
        return self.d_release * math.exp(-(t - self.release) / T_R)

    def observables(self):
        return {"D": self._d()}


def crit(**kw):
    c = dict(
        steady_tolerance=1e-2,
        oscillation_tolerance=0.05,
        relax_threshold=0.01,
        max_load_time=1.0,
        max_relax_time=1.0,
        min_window_s=5e-5,
    )
    c.update(kw)
    return Criteria(**c)


def run(sim, c):
    p = Protocol(sim, 10, c, None)
    while not p.done:
        p.advance()
    return p.state


def test_exponential_loading_and_relaxation():
    st = run(FakeSim(), crit())
    assert st.loading.converged and st.relaxation.converged
    # |dD/dt| t / D < 1e-2 with the slope averaged over the last fifth of the loading (i.e. at
    # about 0.9 t): (t/T) e^{-0.9 t/T} < 1e-2 gives t = 7.4 T, residual 1 - D/D_av = e^{-7.4}
    x = 7.0
    for _ in range(50):  # Newton on x e^{-0.9x} = 0.01
        g = x * math.exp(-0.9 * x) - 0.01
        x -= g / (math.exp(-0.9 * x) * (1 - 0.9 * x))
    assert st.release_time_s / T_L == pytest.approx(x, abs=0.15)
    assert st.D_av == pytest.approx(D_AV, rel=5e-3)
    # decayed at D/D_av < 0.01: t_relax = T_R ln(100) = 4.6 T_R (plus one sample)
    assert st.relaxation.duration_s / T_R == pytest.approx(math.log(100), abs=0.05)
    # the relaxation starts with D(0) = D_av
    first_relax = next(r for r in st.samples if r["phase"] == "relaxation")
    assert first_relax["time_s"] == pytest.approx(st.release_time_s)


def test_time_limit_is_reported_not_hidden():
    st = run(FakeSim(), crit(max_load_time=2e-3))
    assert not st.loading.converged and st.loading.reason == "max_load_time"
    assert st.release_time_s == pytest.approx(2e-3, abs=2e-4)


def test_shear_waits_for_the_oscillation_to_decay():
    sim = FakeSim(setup="shear", oscillation=2.0, period=1.5e-3)
    st = run(sim, crit(min_window_s=3e-3))
    assert st.loading.converged
    t = np.array([r["time_s"] for r in st.samples if r["phase"] == "loading"])
    assert st.oscillation < 0.05
    # the window holds two periods at least
    assert t[-1] > 2 * 3e-3
