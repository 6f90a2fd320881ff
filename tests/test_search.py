"""The vectorised bracket searches behind the sampled loop's peak, bandwidth and first loss of passivity."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.metrics import bandwidth, bandwidth_numeric, peak_gain, peak_numeric
from sea_tune.analysis.search import zoom_argmax, zoom_first
from sea_tune.design.rules import analytic_gains, closed_loop
from sea_tune.model.controllers import get_controller


def test_zoom_argmax_finds_a_smooth_maximum():
    calls = []

    def f(x):
        calls.append(x.size)
        return -((x - 0.3141592653589793) ** 2) + 2.0

    x, v = zoom_argmax(f, 0.0, 1.0)
    assert x == pytest.approx(0.3141592653589793, abs=1e-8) and v == pytest.approx(2.0, abs=1e-15)
    assert len(calls) <= 15  # where golden section took 80 scalar calls


@pytest.mark.parametrize("edge", [1e-9, 0.5, 1.0 - 1e-9, 0.123456789])
def test_zoom_first_brackets_the_first_change(edge):
    lo, hi = zoom_first(lambda x: x >= edge, 0.0, 1.0)
    assert lo < edge <= hi and hi - lo <= 1e-12


def test_zoom_first_takes_the_first_of_two_changes():
    lo, hi = zoom_first(lambda x: (x > 0.2) & (x < 0.25) | (x > 0.7), 0.0, 1.0)
    assert lo <= 0.2 <= hi


@pytest.mark.parametrize("name", ["fsft", "pd", "pd-dob", "fsft-af"])
def test_numeric_peak_and_bandwidth_match_the_exact_ones_on_the_ideal_loop(name):
    """The float searches (used on the sampled loop) against the exact polynomial ones, on the same ideal loop."""
    prob = st.default_problem().ideal()
    ctrl = get_controller(name)
    loop = closed_loop(ctrl, prob, analytic_gains(ctrl, prob))
    for t in [loop.H, *loop.T.values()]:
        pk, wpk = peak_gain(t)
        pn, wn = peak_numeric(t, 1e4)
        assert pn == pytest.approx(pk, rel=1e-12)
        if wpk > 0:
            assert wn == pytest.approx(wpk, rel=1e-5)  # a flat maximum: its place is known to sqrt(eps)
    assert bandwidth_numeric(loop.H, 1e4) == pytest.approx(bandwidth(loop.H), rel=1e-11)
    assert math.isfinite(bandwidth(loop.H))


def test_first_loss_of_passivity_on_the_sampled_loop():
    """pd-dob on the implementation model loses passivity between 70 and 81 Hz (issue 7): Re Z changes sign there."""
    prob = st.default_problem()
    ctrl = get_controller("pd-dob")
    loop = closed_loop(ctrl, prob, analytic_gains(ctrl, prob))
    f = loop.first_nonpassive_hz(10.0)
    assert 70.0 < f < 81.0
    re = loop.Z(2 * np.pi * np.array([f * (1 - 1e-9), f])).real
    assert re[1] < 0 <= re[0] or abs(re[0]) < 1e-12
