"""The :class:`~sea_tune.analysis.loops.Loop` protocol: both models' loops satisfy it, and agree with the old verdicts.

Issue 14: consumers take a ``Loop`` and never ask which model it is, so each
loop's protocol methods must give what the consumers computed before from
each type's own methods (the summary's exact stability, the certificates).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.loops import ClosedLoop, FrequencyResponse, Loop, PassivityVerdict
from sea_tune.analysis.sampled import SampledLoop, SampledPassivity, schur_stable
from sea_tune.exact.passivity import PassivityCertificate, certify
from sea_tune.exact.sign import is_hurwitz
from sea_tune.units import TWO_PI

PROB = st.default_problem()
MODELS = {"ideal": PROB.ideal(), "implementation": PROB}
CASES = [(m, n) for m in MODELS for n in st.PAPER_CONTROLLERS]


@pytest.fixture(scope="module")
def loops() -> dict[tuple[str, str], Loop]:
    return {(m, n): st.closed_loop(n, MODELS[m]) for m, n in CASES}


@pytest.mark.parametrize(("model", "name"), CASES)
def test_both_loop_types_are_loops(loops, model, name):
    loop = loops[model, name]
    assert isinstance(loop, Loop)
    assert type(loop) is (ClosedLoop if model == "ideal" else SampledLoop)
    assert loop.model == model
    assert isinstance(loop.passivity(), PassivityVerdict)


@pytest.mark.parametrize(("model", "name"), CASES)
def test_response_is_h_z_and_t_exactly(loops, model, name):
    loop = loops[model, name]
    f = np.geomspace(0.05, 0.9 * min(loop.valid_below_hz, 1e3), 37)
    r = loop.response(f)
    w = TWO_PI * f
    assert isinstance(r, FrequencyResponse) and r.name == name and r.model == model
    assert np.array_equal(r.frequency_hz, f)
    assert np.array_equal(r.H, loop.H(w)) and np.array_equal(r.Z, loop.Z(w))
    assert set(r.T) == set(loop.T)
    for s, t in loop.T.items():
        assert np.array_equal(r.T[s], t(w)) and np.array_equal(r[f"T_{s}"], t(w))
    assert not r.H.flags.writeable  # frozen: the arrays too


def _old_ideal_stable(loop: ClosedLoop) -> bool:
    """How ``analysis/report.py`` decided it before issue 14: the certificate's Hurwitz test and H's denominator."""
    exact = loop.controller.closed_loop(loop.plant, loop.gains, exact=True)
    return certify(exact.z_num, exact.char).stable and is_hurwitz(exact.h_den)


@pytest.mark.parametrize(("model", "name"), CASES)
def test_stable_agrees_with_the_previous_verdict(loops, model, name):
    loop = loops[model, name]
    if model == "ideal":
        assert loop.stable == _old_ideal_stable(loop)
    else:
        assert loop.stable == schur_stable(loop.characteristic())
    # and on the ideal model of this problem, whatever model the loop above is on
    ideal = st.closed_loop(name, MODELS["ideal"], loop.gains) if model == "ideal" else None
    if ideal is not None:
        assert ideal.stable == _old_ideal_stable(ideal)


def test_ideal_stable_catches_an_unstable_loop():
    """Not always True: the reference cascaded PID with 1000 times its outer integral gain is unstable, exactly."""
    p = MODELS["ideal"]
    g = dataclasses.replace(p.cpid, KIo=1e3 * p.cpid.KIo)
    loop = st.closed_loop("cpid", p, g)
    assert loop.stable is False and loop.stable == _old_ideal_stable(loop)
    assert math.isnan(loop.bandwidth_hz()) and math.isnan(loop.peak_db())
    assert loop.margins().delay_ms == 0.0


@pytest.mark.parametrize(("model", "name"), CASES)
def test_passivity_verdict_agrees_with_the_previous_one(loops, model, name):
    loop = loops[model, name]
    pas = loop.passivity()
    if model == "ideal":
        # the ideal side was certify_controller's exact certificate; it still is, field for field
        old = st.certify_controller(loop.controller, loop.plant, loop.gains)
        assert type(pas) is PassivityCertificate and pas == old
        assert pas.band_hz == (0.0, math.inf) and pas.first_nonpassive_hz is None
    else:
        assert type(pas) is SampledPassivity and pas.band_hz == (0.0, PROB.implementation.passivity_hz)
    rep = st.summarize(loop, MODELS[model])
    assert (rep.passive, rep.min_re_z, rep.min_re_z_hz, rep.passivity) == (pas.passive, pas.min_re_z, pas.min_re_z_hz, pas.reason)
    assert (rep.passivity_band_hz, rep.first_nonpassive_hz) == (pas.band_hz, pas.first_nonpassive_hz)
    assert rep.stable == loop.stable and rep.model == model and rep.valid_below_hz == loop.valid_below_hz


def test_plot_draws_the_response():
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for model in MODELS:
        r = st.closed_loop("pd", MODELS[model]).response()
        which = ("H", "Z", "T_torque")
        fig = r.plot(which, color="k")
        try:
            assert isinstance(fig, matplotlib.figure.Figure)
            axes = np.asarray(fig.axes).reshape(2, len(which))
            for col, name in enumerate(which):
                (mag,), (ph,) = axes[0, col].get_lines(), axes[1, col].get_lines()
                assert np.array_equal(mag.get_xdata(), r.frequency_hz) and np.array_equal(ph.get_xdata(), r.frequency_hz)
                assert np.array_equal(mag.get_ydata(), np.abs(r[name]))
                assert np.array_equal(ph.get_ydata(), np.degrees(np.unwrap(np.angle(r[name]))))
        finally:
            plt.close(fig)


def test_response_rejects_bad_frequencies():
    loop = st.closed_loop("pd", MODELS["ideal"])
    for bad in ([], [[1.0]], [-1.0], [math.nan]):
        with pytest.raises(st.ParameterError, match="f_hz must be"):
            loop.response(bad)
    with pytest.raises(st.ParameterError, match="unknown response 'T_nope'"):
        loop.response([1.0])["T_nope"]


def test_summary_response_is_the_loop_response():
    """``summarize(..., response=n)`` tabulates :meth:`Loop.response` on :meth:`Loop.log_grid_hz`."""
    for model, prob in MODELS.items():
        loop = st.closed_loop("pd", prob)
        rep = st.summarize(loop, prob, response=7)
        r = loop.response(loop.log_grid_hz(7))
        assert rep.response == r.to_dict(("H", "Z"))
        top = 1000.0 if model == "ideal" else PROB.implementation.nyquist_hz
        assert rep.response["frequency_hz"][-1] == pytest.approx(top, rel=1e-8)
