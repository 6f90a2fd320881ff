"""Robust by default (issue 16): the scenario box, its proofs, float32 gains, the stability margin, and the nominal path."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.errors import ParameterError
from sea_tune.model.controllers import get_controller
from sea_tune.tuning.formulation import resolve
from sea_tune.tuning.robust import decays, float32_gains
from sea_tune.tuning.scenarios import PASSIVITY_FRACTION, ROBUSTNESS_DEFAULT, STABILITY_DELTA, robustness_of, scenarios_of
from sea_tune.tuning.spec import TuneSpec
from sea_tune.tuning.verify import check_all

GOLDEN = Path(__file__).parent / "golden"


@pytest.fixture(scope="module")
def robust_cpid(solved_cpid_default):
    return solved_cpid_default


def test_the_default_box_has_every_corner_at_both_delays():
    p = st.default_problem()
    scen = scenarios_of(p, TuneSpec())
    assert robustness_of(p, TuneSpec()) == ROBUSTNESS_DEFAULT
    assert len(scen) == 2 + 2 * 8
    assert scen[0].name == "nominal" and scen[1].name == "delay 2"
    n = p.implementation.delay_samples
    seen = set()
    for sc in scen[2:]:
        q = sc.problem
        errs = tuple(round(getattr(q.plant, k) / getattr(p.plant, k) - 1, 12) for k in ("inertia", "damping", "stiffness"))
        assert all(abs(abs(e) - 0.1) < 1e-12 for e in errs)
        seen.add((q.implementation.delay_samples, errs))
        assert q.law_plant == p.plant  # the controller keeps its nominal model
    assert len(seen) == 16 and {d for d, _ in seen} == {n, n + 1}
    # the ideal model and robustness 0 keep today's scenarios
    assert len(scenarios_of(p, TuneSpec(robustness=0.0))) == 2
    assert robustness_of(p.ideal(), TuneSpec()) == 0.0


def test_a_model_error_leaves_the_controllers_model_alone():
    """The DOB's nominal inverse and AF's inertia stay the designed ones when the plant is off (the drive does not know)."""
    p = st.default_problem()
    for name in ("pd-dob", "fsft-af"):
        ctrl = get_controller(name)
        g = st.analytic_gains(ctrl, p)
        off = p.with_plant_errors({"inertia": 0.1})
        law_nominal = ctrl.discrete_law(p.plant, g, p.implementation, exact=True)
        assert SampledLoop(ctrl, off, g)._exact_law == law_nominal
        # and the loop differs from one whose controller knew the error
        knows = replace(off, controller_plant=None)
        assert SampledLoop(ctrl, knows, g)._exact_law != law_nominal
        # the ideal loop too: interconnection of the nominal law with the varied plant
        cl = st.closed_loop(ctrl, off.ideal(), g)
        polys = ctrl.closed_loop(off.plant, g, model=p.plant)
        assert np.allclose(cl.polys.char, polys.char)


@pytest.mark.parametrize("bad", [-0.1, 0.6, math.nan, "0.1", True])
def test_robustness_key_is_checked(bad):
    with pytest.raises(ParameterError, match="tune.robustness"):
        TuneSpec(robustness=bad)


def test_robustness_and_scenarios_together_are_refused():
    with pytest.raises(ParameterError, match="not both"):
        TuneSpec(robustness=0.1, scenarios={"stiffness": [-0.1, 0.1]})
    with pytest.raises(ParameterError, match="implementation model only"):
        resolve(st.default_problem().ideal(), get_controller("cpid"), TuneSpec(robustness=0.1))


def test_the_default_cpid_is_robust(robust_cpid):
    """optimal; every scenario proved; spectral radius <= 1 - delta; float32 gains proved; a passivity floor."""
    prob, res = robust_cpid
    assert res.status == "optimal"
    assert len(res.scenarios) == 18
    assert all(s["stable"] and s["passive"] for s in res.scenarios)
    assert max(s["spectral_radius"] for s in res.scenarios) <= 1 - STABILITY_DELTA
    names = {c["name"]: c for c in res.checks}
    assert names["stability_margin"]["ok"] and names["float32_gains"]["ok"]
    rob = res.robustness
    assert rob["error"] == ROBUSTNESS_DEFAULT and rob["passivity_floor"] > 0
    assert rob["sampled"]["stable"] and rob["sampled"]["passive"]
    # the passivity floor holds in every scenario (proved by the passivity constraint)
    assert min(s["min_re_z"] for s in res.scenarios) >= rob["passivity_floor"] * (1 - 1e-9)
    # the float32 gains themselves, proved again here in the worst scenario
    r = resolve(prob, get_controller("cpid"), TuneSpec())
    g32 = float32_gains(r, res.gains)
    worst = min(r.scenarios, key=lambda sc: SampledLoop(get_controller("cpid"), sc.problem, res.gains).passivity().min_re_z)
    lp = SampledLoop(get_controller("cpid"), worst.problem, g32)
    assert lp.stable and lp.passivity().passive and decays(lp, STABILITY_DELTA)


def test_the_default_cpid_passes_the_robustness_study(robust_cpid):
    """sea-tune robust --error-pct 10 --samples 64: 100 % stable and passive (the corners are proved; the study samples)."""
    prob, res = robust_cpid
    rep = st.robustness(prob, "cpid", res.gains, errors={"inertia": 0.1, "damping": 0.1, "stiffness": 0.1}, samples=64)
    assert all(c.stable and c.passive for c in rep.cases), [c for c in rep.cases if not (c.stable and c.passive)][:3]


def test_robustness_zero_reproduces_the_nominal_optimum():
    """Nothing silently changes for robustness = 0: today's optimum (golden, recorded before) to 1e-6 dB."""
    want = json.loads((GOLDEN / "solve_cpid_nominal.json").read_text())["output"]
    res = st.solve(st.default_problem(), "cpid", TuneSpec(robustness=0.0))
    assert res.status == "optimal"
    assert abs(res.objective - want["objective"]) <= 1e-6
    assert res.robustness is None and "robustness" not in res.to_dict()
    assert len(res.scenarios) == 2


def test_an_unstable_margin_is_refused_exactly():
    """decays() is exact: a loop is refused at a delta above its own 1 - spectral radius and accepted below."""
    p = st.default_problem()
    lp = SampledLoop(get_controller("cpid"), p, p.cpid)
    gap = 1 - lp.spectral_radius()
    assert 0 < gap < 0.1
    assert decays(lp, gap * 0.99) and not decays(lp, gap * 1.01)


def test_the_reference_is_a_feasible_point_of_the_robust_spec():
    """The default spec's budgets and margins are met by the reference itself (the start), in every scenario."""
    p = st.default_problem()
    for name in ("cpid", "pd-dob", "pd", "fsft-af"):
        r = resolve(p, get_controller(name), TuneSpec())
        assert r.passivity_floor >= 0
        checks, stable = check_all(r, r.reference_gains)
        assert stable, name
        bad = [c.name for c in checks if not c.ok]
        assert not bad, (name, bad)


def test_passivity_floor_is_a_fraction_of_the_references_worst():
    p = st.default_problem()
    ctrl = get_controller("cpid")
    r = resolve(p, ctrl, TuneSpec())
    lows = [st.closed_loop(ctrl, sc.problem, r.reference_gains).min_re_z(0.0, 50.0)[0] for sc in r.scenarios]
    assert r.passivity_floor == pytest.approx(PASSIVITY_FRACTION * min(lows), rel=1e-12)
