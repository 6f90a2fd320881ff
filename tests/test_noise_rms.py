"""The bound on the total RMS noise torque (``tune.noise_rms_max``), and the NLP cache that serves a sweep of bounds.

The bound is posed in the NLP on fixed Gauss-Legendre nodes and verified with
the report's adaptive integral; these tests check the quadrature against that
integral, that a tuned answer meets the bound as the report measures it, that
the convex paths (which cannot pose it) are not chosen, and that a cached NLP
rebound to another bound is the same problem, bit for bit, as a fresh build.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.metrics import linear_band_nodes
from sea_tune.design.rules import analytic_gains, closed_loop
from sea_tune.errors import ParameterError
from sea_tune.model.controllers import get_controller
from sea_tune.status import Status
from sea_tune.tuning.backends import choose
from sea_tune.tuning.backends.ipopt import THREAD_CACHES, NLPCache, TunerNLP, structure_key
from sea_tune.tuning.formulation import initial_grids, resolve
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec
from sea_tune.tuning.tolerances import TOLERANCES
from sea_tune.units import TWO_PI

ANALYTIC = ("fsft", "fsfm", "pd", "pd-dob", "fsft-dob", "pd-af", "fsft-af")


def _total(res) -> float:
    return math.sqrt(sum(x * x for x in res.report.noise_rms.values()))


@pytest.mark.parametrize("model", ["ideal", "implementation"])
@pytest.mark.parametrize("name", ANALYTIC)
def test_quadrature_matches_the_reports_integral(model, name):
    """The NLP's fixed nodes give each stable analytic design's noise RMS within a fifth of the NLP's margin."""
    prob = st.default_problem()
    prob = prob.ideal() if model == "ideal" else prob
    ctrl = get_controller(name)
    loop = closed_loop(ctrl, prob, analytic_gains(ctrl, prob))
    band = prob.analysis.noise_band_hz
    f, w = linear_band_nodes(band)
    assert w.sum() == pytest.approx(1.0, rel=1e-12)
    exact = loop.noise_rms(band, {s: prob.sensors.sigma(s) for s in loop.T})
    for s, t in loop.T.items():
        sig = prob.sensors.sigma(s)
        quad = math.sqrt(float(np.sum(w * (t.mag(TWO_PI * f) * sig) ** 2)))
        assert quad == pytest.approx(exact[s], rel=0.2 * TOLERANCES.quadrature), (name, s)


def test_quadrature_of_a_flat_and_a_first_order_spectrum():
    """Against closed forms: white noise through 1 gives sigma; through 1/(1 + s/a), sigma sqrt(a atan(B/a) / B)."""
    band = (0.0, 500.0)
    f, w = linear_band_nodes(band)
    assert math.sqrt(np.sum(w)) == pytest.approx(1.0, rel=1e-14)
    a = TWO_PI * 7.0
    mag2 = 1.0 / (1.0 + (TWO_PI * f / a) ** 2)
    B = TWO_PI * band[1]
    assert math.sqrt(np.sum(w * mag2)) == pytest.approx(math.sqrt(a * math.atan(B / a) / B), rel=1e-9)


@pytest.mark.parametrize("bad", [-1.0, 0.0, math.nan, math.inf, "0.01", 1e7])
def test_bad_bounds_name_the_field(bad):
    with pytest.raises(ParameterError, match="tune.noise_rms_max"):
        TuneSpec(noise_rms_max=bad)


def test_a_problem_file_takes_the_bound(tmp_path):
    text = Path(__file__).resolve().parents[1].joinpath("problems", "symbitron.toml").read_text()
    assert "[tune]" not in text
    doc = tmp_path / "p.toml"
    doc.write_text(text + "\n[tune]\nnoise_rms_max = -0.01\n")
    with pytest.raises(ParameterError, match="tune.noise_rms_max must be positive"):
        solve(doc, "pd")


@pytest.fixture(scope="module")
def ideal_cpid(solved_cpid_ideal):
    return solved_cpid_ideal


def test_the_bound_binds_and_holds_as_the_report_measures_it(ideal_cpid):
    """The default ideal cascaded PID's own RMS as the bound, every sensor's ASD budget lifted: a certified answer
    that meets it (measured by the report's integral), binding, no worse than the unbounded answer's objective."""
    prob, base = ideal_cpid
    assert base.status == Status.OPTIMAL
    eps = _total(base)
    lifted = {s: 1e3 for s in base.report.noise_rms}
    # from the unbounded answer (which the NLP's 1e-6 margin puts just outside the bound): the landscape of the
    # ideal cascaded PID has several branches, and cold starts need not find the one the unbounded answer is on
    res = solve(prob, "cpid", TuneSpec(noise_rms_max=eps, noise_asd_max=lifted), warm_start=base)
    assert res.status == Status.OPTIMAL, res.message
    assert _total(res) <= eps
    assert _total(res) >= eps * (1 - 2 * TOLERANCES.quadrature)  # it binds: the NLP's margin, no more
    assert "noise_rms" in res.binding
    assert res.objective <= base.objective + 1e-4  # the ASD budgets are lifted: no worse, but for the margin
    assert "the total noise RMS within its bound by adaptive numerical integration" in res.message


def test_an_unattainable_bound_is_infeasible_and_says_how_close(ideal_cpid):
    prob, base = ideal_cpid
    lifted = {s: 1e3 for s in base.report.noise_rms}
    res = solve(prob, "cpid", TuneSpec(noise_rms_max=0.5 * _total(base), noise_asd_max=lifted))
    assert res.status == Status.INFEASIBLE
    assert "total noise RMS <=" in res.message and "N m RMS" in res.message and "tune.noise_rms_max" in res.message


@pytest.mark.parametrize("spec", [TuneSpec(noise_rms_max=0.01), TuneSpec(noise_weight=1.0)])
def test_the_convex_paths_do_not_take_what_they_cannot_pose(spec):
    """An add-on's alpha alone goes to the NLP when the spec has an RMS bound or a noise penalty, and
    ``method = "convex"`` says why it cannot."""
    prob = st.default_problem().ideal()
    ctrl = get_controller("pd-dob")
    r = resolve(prob, ctrl, spec)
    assert r.free == ["alpha"]
    assert [b.name for b in choose(r)] == [choose(resolve(prob, ctrl, TuneSpec(method="nlp")))[0].name]
    with pytest.raises(ParameterError, match='"convex" poses neither tune.noise_weight nor tune.noise_rms_max'):
        choose(resolve(prob, ctrl, replace(spec, method="convex")))


def test_alpha_with_an_rms_bound_is_solved_and_met():
    prob = st.default_problem().ideal()
    base = solve(prob, "pd-dob")
    eps = 0.995 * _total(base)
    res = solve(prob, "pd-dob", TuneSpec(noise_rms_max=eps))
    assert res.status == Status.OPTIMAL, res.message
    assert res.solver["method"].startswith("nlp")
    assert _total(res) <= eps


# ------------------------------------------------------------ the NLP cache


def _two_bounds(model: str):
    prob = st.default_problem()
    prob = prob.ideal() if model == "ideal" else prob
    ctrl = get_controller("pd")
    r1 = resolve(prob, ctrl, TuneSpec(noise_rms_max=0.02, noise_weight=0.5))
    r2 = resolve(prob, ctrl, TuneSpec(noise_rms_max=0.015, noise_weight=2.0, resonance_peak_db=3.0))
    return r1, r2


@pytest.mark.parametrize("model", ["ideal", "implementation"])
def test_a_rebound_nlp_is_a_fresh_build_bit_for_bit(model):
    """Same structure, other bounds: one cache entry; the rebound parameters and every solve equal a fresh build's."""
    r1, r2 = _two_bounds(model)
    g1, g2 = initial_grids(r1), initial_grids(r2)
    assert structure_key(r1, g1, False) == structure_key(r2, g2, False)
    assert structure_key(r1, g1, False) != structure_key(r1, g1, True)
    cache = NLPCache()
    first = cache.nlp(r1, g1)
    again = cache.nlp(r2, g2)
    assert len(cache) == 1 and cache.builds == 1 and again.solver is first.solver
    fresh = TunerNLP(r2, g2)
    np.testing.assert_array_equal(again.p, fresh.p)
    assert again.constant == fresh.constant and again.group_names == fresh.group_names
    np.testing.assert_array_equal(again.lbg, fresh.lbg)
    np.testing.assert_array_equal(again.ubg, fresh.ubg)
    np.testing.assert_array_equal(first.p, TunerNLP(r1, g1).p)
    assert not np.array_equal(first.p, again.p)  # the bounds differ, so do the parameters
    x0 = np.array([math.log(r2.start[n]) for n in r2.free])
    a, b = again.solve(x0), fresh.solve(x0)
    assert a.status == b.status and a.iterations == b.iterations
    np.testing.assert_array_equal(a.x, b.x)
    assert a.f == b.f


@pytest.mark.parametrize("model", ["ideal", "implementation"])
def test_a_lifted_bound_first_does_not_drop_the_constraint_later(model):
    """A front's loud anchor lifts the resonance peak (c ~ 1e20, where ratio/c - 1 is -1 in floats): the cached
    NLP must still pose the peak for the tight bounds rebound to it, as a fresh build does."""
    prob = st.default_problem()
    prob = prob.ideal() if model == "ideal" else prob
    ctrl = get_controller("pd")
    lifted = resolve(prob, ctrl, TuneSpec(resonance_peak_db=200.0))
    tight = resolve(prob, ctrl, TuneSpec(resonance_peak_db=0.5))
    g1, g2 = initial_grids(lifted), initial_grids(tight)
    assert structure_key(lifted, g1, False) == structure_key(tight, g2, False)
    cache = NLPCache()
    first = cache.nlp(lifted, g1)
    again = cache.nlp(tight, g2)
    fresh = TunerNLP(tight, g2)
    assert "resonance_peak" not in again.constant and again.constant == fresh.constant == first.constant
    np.testing.assert_array_equal(again.lbg, fresh.lbg)
    x0 = np.array([math.log(tight.start[n]) for n in tight.free])
    a, b = again.solve(x0), fresh.solve(x0)
    np.testing.assert_array_equal(a.x, b.x)
    res = solve(prob, "pd", TuneSpec(resonance_peak_db=0.5), nlp_cache=cache)  # through the cache, after the lifted build
    assert res.status != Status.INFEASIBLE or "does not depend on the free gains" not in res.message


def test_each_thread_has_its_own_nlp_cache():
    import threading

    seen = []
    t = threading.Thread(target=lambda: seen.append(THREAD_CACHES.current()))
    t.start()
    t.join()
    assert seen[0] is not THREAD_CACHES.current() and THREAD_CACHES.current() is THREAD_CACHES.current()


def test_another_structure_is_another_nlp():
    r1, _ = _two_bounds("ideal")
    r3 = resolve(r1.problem, r1.controller, TuneSpec(noise_rms_max=0.02, passivity_margin=0.01))  # one more constraint
    assert structure_key(r1, initial_grids(r1), False) != structure_key(r3, initial_grids(r3), False)


def test_warm_cuts_are_validated_and_carried(ideal_cpid):
    prob, base = ideal_cpid
    cuts = base.solver["cuts_hz"]
    assert isinstance(cuts, dict) and all(all(f > 0 for f in v) for v in cuts.values())
    assert any(cuts.values())  # the answer needed cuts
    with pytest.raises(ParameterError, match="warm_cuts must be a dict"):
        solve(prob, "cpid", warm_start=base, warm_cuts=[1.0])
    with pytest.raises(ParameterError, match="warm_cuts.passivity"):
        solve(prob, "cpid", warm_start=base, warm_cuts={"passivity": [-1.0]})
    with pytest.raises(ParameterError, match="warm_cuts.passivity must be a list"):
        solve(prob, "cpid", warm_start=base, warm_cuts={"passivity": 1.0})
    with pytest.raises(ParameterError, match="warm_cuts: unknown constraint"):
        solve(prob, "cpid", warm_start=base, warm_cuts={"passivty": [1.0]})
    # a continuation from the answer itself, with its cuts in its first grid: the same answer, from one start
    again = solve(prob, "cpid", replace(TuneSpec(), multistart=1), warm_start=base)
    assert again.status == Status.OPTIMAL and again.solver["starts"] == 1
    assert again.solver["rounds"][0]["grid_points"] == base.solver["rounds"][0]["grid_points"] + sum(map(len, cuts.values()))
    # past half the spare slots its NLP is built on the whole grid, and its optimum may end a hair apart
    assert again.objective == pytest.approx(base.objective, abs=1e-4)


def test_a_bound_the_convex_answer_meets_keeps_the_exact_answer():
    """pd-dob's alpha with an RMS bound just above its unbounded answer's: the convex answer, exact at the
    passivity limit (the NLP would back off it by its grid margin), carrying a met noise_rms check."""
    prob = st.default_problem().ideal()
    base = solve(prob, "pd-dob")
    assert base.solver["method"].startswith("convex")
    res = solve(prob, "pd-dob", TuneSpec(noise_rms_max=1.001 * _total(base)))
    assert res.status == Status.OPTIMAL and res.solver["method"].startswith("convex")
    assert "relaxation" in res.solver
    assert res.gains.as_dict()["alpha"] == base.gains.as_dict()["alpha"]
    assert res.objective == base.objective
    assert _total(res) <= 1.001 * _total(base)
    assert "noise_rms" not in res.binding


def test_a_split_multistart_is_the_whole_one():
    """The better certified of the two halves of the starts (start_part) is the whole multi-start's answer.

    The same optimum, not the same bits: starts that reach one local optimum share one trajectory, represented
    by the start with the lowest first-round grid objective (the whole multi-start picks among its eight starts,
    a half among its four), and IPOPT brings different starts to the optimum to its convergence tolerance, not
    to identical bits (here 3.5e-15 dB apart, on some machines identical). So the answers agree to the tuner's
    "same optimum" figures: objective 1e-9 dB (benchmarks/bench_seeds.py), gains 1e-9 relative.
    """
    prob = st.default_problem().ideal()
    whole = solve(prob, "pd")
    halves = [solve(prob, "pd", start_part=(k, 2)) for k in range(2)]
    assert sum(h.solver["starts"] for h in halves) == whole.solver["starts"]
    best = min((h for h in halves if h.status == Status.OPTIMAL), key=lambda h: h.objective)
    assert best.objective == pytest.approx(whole.objective, rel=0, abs=1e-9)
    want = whole.gains.as_dict()
    assert best.gains.as_dict().keys() == want.keys()
    assert all(v == pytest.approx(want[k], rel=1e-9) for k, v in best.gains.as_dict().items())
    for bad in [(2, 2), (-1, 2), (0, 0), [0, 2], (0.0, 2)]:
        with pytest.raises(ParameterError, match="start_part"):
            solve(prob, "pd", start_part=bad)
