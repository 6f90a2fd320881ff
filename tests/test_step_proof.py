"""The proved step-response bound (issue 18, item 3): tight, honest when it cannot close, refused on bad input."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from sea_tune.analysis.step_proof import StepProof, prove_step
from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.model.gains import TorqueFeedbackGains
from sea_tune.model.problem import load_problem


@pytest.fixture(scope="module")
def problem():
    return load_problem(None)


@pytest.mark.parametrize("name", ["fsft", "cpid", "pd-dob", "mrac"])
@pytest.mark.parametrize("ideal", [False, True])
def test_proof_encloses_the_figure_and_certifies_just_above_it(problem, name, ideal):
    loop = closed_loop(name, problem.ideal() if ideal else problem)
    info = loop.step_info()
    pr = prove_step(loop, info.overshoot_pct + 0.01)
    assert pr.certified and pr.verdict == "certified", pr.reason
    assert pr.overshoot_lower_pct <= info.overshoot_pct <= pr.overshoot_upper_pct
    assert pr.overshoot_upper_pct - pr.overshoot_lower_pct < 1e-3  # percentage points
    assert pr.inter_sample_bound >= info.peak * (1 - 1e-12)  # a proved bound of the maximum between samples
    assert 0 <= pr.tail_bound < 1e-6 and pr.contraction < 1 and pr.trajectory_error < 1e-6
    d = json.loads(json.dumps(pr.to_dict()))
    assert d["verdict"] == "certified" and d["horizon_ms"] == pytest.approx(pr.horizon_ms)


def _fsft_with_overshoot(problem, target_pct):
    """fsft on the default problem with KD scaled (bisection) so that its overshoot is ``target_pct``."""
    base = closed_loop("fsft", problem)
    g0 = base.gains
    lo, hi = 1.0, 1.1  # more derivative action, less overshoot: 5.46 % at 1, 3.71 % at 1.1 (monotone between)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        os = closed_loop("fsft", problem, replace(g0, KD=g0.KD * mid)).step_info().overshoot_pct
        lo, hi = (mid, hi) if os > target_pct else (lo, mid)
    return closed_loop("fsft", problem, replace(g0, KD=g0.KD * 0.5 * (lo + hi)))


def test_the_proof_is_tight_at_five_percent(problem):
    above = _fsft_with_overshoot(problem, 5.01)
    below = _fsft_with_overshoot(problem, 4.99)
    assert above.step_info().overshoot_pct == pytest.approx(5.01, abs=1e-9)
    assert below.step_info().overshoot_pct == pytest.approx(4.99, abs=1e-9)
    no = prove_step(above, 5.0)
    yes = prove_step(below, 5.0)
    assert not no.certified and no.verdict == "not_certified"
    assert no.overshoot_lower_pct > 5.0 and "at least" in no.reason  # violated, proved
    assert yes.certified, yes.reason
    assert yes.overshoot_upper_pct <= 5.0


def test_settling_time_is_proved_after_it_and_not_before(problem):
    loop = closed_loop("pd", problem)
    ts = loop.step_info().settling_time_ms
    assert prove_step(loop, 25.0, settling_time_ms=1.02 * ts).certified
    early = prove_step(loop, 25.0, settling_time_ms=0.9 * ts)
    assert not early.certified and "settling band" in early.reason
    wide = prove_step(loop, 25.0, settling_time_ms=0.9 * ts, settling_band=0.05)
    assert wide.certified == (loop.step_info(0.05).settling_time_ms < 0.9 * ts)


def test_unstable_loop_is_not_certified(problem):
    loop = closed_loop("pd", problem, TorqueFeedbackGains(KP=200.0, KD=5.0))
    pr = prove_step(loop, 5.0)
    assert not pr.certified and "unstable" in pr.reason
    assert isinstance(pr, StepProof) and math.isnan(pr.overshoot_upper_pct)


@pytest.mark.parametrize("bound", [-1.0, math.nan, math.inf, "5"])
def test_bad_overshoot_bound_is_refused(problem, bound):
    with pytest.raises(ParameterError, match="overshoot_pct"):
        prove_step(closed_loop("pd", problem), bound)


@pytest.mark.parametrize("band", [0.0, 1.0, math.nan])
def test_bad_settling_band_is_refused(problem, band):
    with pytest.raises(ParameterError, match="settling_band"):
        prove_step(closed_loop("pd", problem), 5.0, settling_band=band)
