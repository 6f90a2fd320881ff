"""The sampled loop's bandwidth, proved (issue 17, item 17): a dip the grid steps over is found, and the figure says
how it was found."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.bandwidth import BANDWIDTH_RTOL, proved_bandwidth_hz
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.analysis.series import z_series_at
from sea_tune.units import TWO_PI


class NotchedLoop(SampledLoop):
    """A sampled loop whose H has a narrow notch ``(s^2 + 2 zz wn s + wn^2)/(s^2 + 2 zp wn s + wn^2)`` at ``f_hz``."""

    def __init__(self, *args, f_hz: float, zz: float = 1e-5, zp: float = 3e-4, **kw):
        super().__init__(*args, **kw)
        self.notch = (TWO_PI * f_hz, zz, zp)

    def _factors(self, s):
        wn, zz, zp = self.notch
        return s * s + 2 * zz * wn * s + wn * wn, s * s + 2 * zp * wn * s + wn * wn

    def fractions(self, w, which=None):  # the float responses are made from these
        out = dict(super().fractions(w, which))
        if "H" in out:
            zn, zd = self._factors(1j * np.asarray(w, float))
            num, den = out["H"]
            out["H"] = (num * zn, den * zd)
        return out

    def fraction_series(self, c, t0, n, which=("H", "Z")):
        import flint

        out = dict(super().fraction_series(c, t0, n, which))
        if "H" in out:
            _, _, _, _, th = z_series_at(c, t0, n)
            s = flint.acb(0, 1) * th * (1 / flint.arb(self.period_s))
            zn, zd = self._factors(s)
            num, den = out["H"]
            out["H"] = (num * zn, den * zd)
        return out


def test_a_dip_the_grid_steps_over_is_found_and_proved():
    prob = st.default_problem()
    name = "fsft-af"
    plain = SampledLoop(name, prob, st.analytic_gains(name, prob))
    grid = np.logspace(-3, math.log10(plain.valid_below_hz), 4000)  # the float search's grid (metrics._grid_hz)
    i = int(np.searchsorted(grid, 40.0))
    f_notch = math.sqrt(grid[i] * grid[i + 1])  # between two of its points
    loop = NotchedLoop(name, prob, st.analytic_gains(name, prob), f_hz=f_notch)
    grid_bw = loop.bandwidth_hz()
    assert grid_bw == pytest.approx(plain.bandwidth_hz(), rel=1e-3)  # the float search steps over the notch
    bw, ok = proved_bandwidth_hz(loop)
    assert ok and bw < f_notch < grid_bw
    # independently: |H| is below the threshold just above the proved figure, and above it on a fine grid below
    thr = abs(loop.H.dc_gain) / math.sqrt(2)
    assert loop.H.mag(TWO_PI * bw * (1 + 2 * BANDWIDTH_RTOL)) < thr
    f = np.linspace(1e-3, bw * (1 - 2 * BANDWIDTH_RTOL), 400001)
    assert np.all(loop.H.mag(TWO_PI * f) >= thr)
    assert loop.checked_bandwidth_hz() == (bw, "proved")


def test_the_figure_says_how_it_was_found():
    prob = st.default_problem()
    rep = st.summarize(st.closed_loop("pd-dob", prob), prob)
    assert (rep.bandwidth_check, rep.resonance_peak_check) == ("sampled", "sampled")
    proved = st.summarize(st.closed_loop("pd-dob", prob), prob, prove_bandwidth=True)
    assert proved.bandwidth_check == "proved" and proved.bandwidth_hz == rep.bandwidth_hz
    ideal = st.summarize(st.closed_loop("pd-dob", prob, ideal=True), prob.ideal())
    assert (ideal.bandwidth_check, ideal.resonance_peak_check) == ("roots", "roots")
