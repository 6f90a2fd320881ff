"""Properties of every registered controller on random plants and targets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given, settings
from strategies import problems

import sea_tune as st

NAMES = list(st.CONTROLLERS) + ["cpid-dob", "mrac-af", "fsfm-dob", "pd-af-dob"]


@pytest.mark.parametrize("name", NAMES)
@settings(derandomize=True, max_examples=25, deadline=None)
@given(prob=problems())
def test_dc_gain_one_and_stable(name, prob):
    try:
        cl = st.closed_loop(name, prob)
    except st.UnattainableTargetError:
        assume(False)  # inner loop not passive on its own: no alpha exists
    rep = st.summarize(cl, prob)
    assert rep.dc_gain == pytest.approx(1.0, rel=1e-9)
    assert rep.stable
    assert np.all(cl.H.poles().real < 0)
    # the noise sensitivities and H share the closed-loop modes: all finite on the axis
    for t in cl.T.values():
        assert np.all(np.isfinite(t(np.logspace(-2, 4, 50))))
    if isinstance(cl.gains, st.AddonGains):
        # the analytic alpha is certified passive, and it is the supremum unless clipped at 1
        assert rep.passive
        a_max = st.alpha_max(cl.controller, prob.plant, cl.gains.inner, cl.gains.filter_hz)
        assert cl.gains.alpha == min(1.0, a_max)
        if a_max < 1.0 - 1e-6:
            above = dataclasses.replace(cl.gains, alpha=a_max * (1 + 1e-6) + 1e-12)
            assert not st.certify_controller(cl.controller, prob.plant, above).passive


@pytest.mark.parametrize("name", ["fsft", "fsfm", "pd", "mrac"])
@settings(derandomize=True, max_examples=40, deadline=None)
@given(prob=problems(with_cpid=False))
def test_analytic_tuning_meets_bandwidth(name, prob):
    try:
        rep = st.summarize(st.closed_loop(name, prob), prob)
    except st.UnattainableTargetError:
        assume(False)
    assert rep.bandwidth_hz == pytest.approx(prob.target.bandwidth_hz, rel=1e-6)
