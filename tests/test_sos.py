"""sea_tune.model.sos.zpk2sos is scipy.signal.zpk2sos(pairing="nearest"): the same sections to the last bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs
from scipy.signal import zpk2sos as scipy_zpk2sos

import sea_tune as st
from sea_tune.model.sos import zpk2sos


def _roots(draw, n_real, n_pairs, radius):
    r = [draw(hs.floats(-radius, radius)) for _ in range(n_real)]
    c = []
    for _ in range(n_pairs):
        x, y = draw(hs.floats(-radius, radius)), draw(hs.floats(1e-3, radius))
        c += [complex(x, y), complex(x, -y)]
    return np.asarray(r + c, dtype=complex if c else float)


@hs.composite
def zpk(draw):
    z = _roots(draw, draw(hs.integers(0, 4)), draw(hs.integers(0, 2)), 1.5)
    p = _roots(draw, draw(hs.integers(0, 4)), draw(hs.integers(0, 2)), 0.9999)
    return z, p, draw(hs.floats(-10, 10))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(zpk())
def test_sections_are_scipys_bit_for_bit(case):
    z, p, k = case
    assert np.array_equal(zpk2sos(z, p, k), scipy_zpk2sos(z, p, k, pairing="nearest"))


@pytest.mark.parametrize("name", st.PAPER_CONTROLLERS)
def test_the_programs_sections_are_scipys(name, monkeypatch):
    """Every paper controller's program is the same with scipy's zpk2sos (the golden export pins pd-dob too)."""
    import scipy.signal

    import sea_tune.model.sos as sos
    from sea_tune.bench.program import build_program

    prob = st.default_problem()
    g = st.analytic_gains(name, prob)
    ours = build_program(name, prob.plant, g, prob.implementation)
    monkeypatch.setattr(sos, "zpk2sos", lambda z, p, k: scipy.signal.zpk2sos(z, p, k, pairing="nearest"))
    assert build_program(name, prob.plant, g, prob.implementation) == ours
