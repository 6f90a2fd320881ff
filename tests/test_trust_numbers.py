"""Issue 17, items 18-19: every scenario's stability margin in the result, and messages that quote the scenario
that fails (and a solver failure that names the targets or becomes an answer)."""

from __future__ import annotations

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.status import Status
from sea_tune.tuning.backends.ipopt import nlp as nlp_mod


def test_every_scenario_reports_its_stability_margin(solved_cpid_default):
    prob, res = solved_cpid_default
    assert res.status == Status.OPTIMAL
    names = [s["name"] for s in res.scenarios]
    assert names[:2] == ["nominal", "delay 2"] and len(names) == 18  # then the robust box's 16 corners
    for s, delay in zip(res.scenarios, (1, 2)):
        # independently: the float characteristic polynomial's roots (numpy), with the scenario's delay
        loop = SampledLoop("cpid", prob, res.gains)
        p = [float(c) for c in loop.characteristic(delay)][::-1]
        rho = float(np.max(np.abs(np.roots(p))))
        assert s["stable"] and s["spectral_radius"] < 1
        assert s["spectral_radius"] == pytest.approx(rho, rel=1e-7)
        assert s["passive"] and s["min_re_z"] >= 0
    worst = max(res.scenarios, key=lambda s: s["spectral_radius"])
    assert f"spectral radius {worst['spectral_radius']:.6g}, {worst['name']}" in res.message
    d = res.to_dict()
    assert d["scenarios"] == res.scenarios and st.TuneResult.from_dict(d).scenarios == res.scenarios


def test_the_ideal_model_reports_its_slowest_pole(solved_cpid_ideal):
    _, res = solved_cpid_ideal
    (s,) = res.scenarios
    assert s["spectral_radius"] is None and s["max_pole_real_rad_s"] < 0 and s["stable"]
    assert f"slowest pole at {s['max_pole_real_rad_s']:.4g} rad/s" in res.message


def test_an_infeasibility_quotes_the_scenario_that_fails():
    """fsfm at 20 Hz on the default problem: passivity fails with one more sample of delay, not nominally (where the
    least-violating design has Re Z > 0); the message must quote the failing scenario's figure."""
    res = st.solve(st.default_problem(), "fsfm", bandwidth_hz=20.0)
    assert res.status == Status.INFEASIBLE
    assert "in scenario 'delay 2'" in res.message
    value = float(res.message.split("min Re Z = ")[1].split(" ")[0])
    assert value < 0, res.message


def test_a_solver_failure_from_every_start_becomes_an_answer_or_names_the_targets(monkeypatch):
    """IPOPT ending 'Feasible_Point_Found' from every start of the first round (as the audit saw, x8) used to be a
    solver_error naming no target; the feasible point the elastic problem finds is now the start of another run."""
    real = nlp_mod.TunerNLP.solve
    calls = {"n": 0}

    def flaky(self, x0, lam_g0=None, state=None):
        if not self.elastic and calls["n"] < 5:  # the first round's five starts (multistart 1 + four fixed)
            calls["n"] += 1
            return nlp_mod.NLPSolution(Status.SOLVER_ERROR, "Feasible_Point_Found", np.asarray(x0, float), float("inf"), 3)
        return real(self, x0, lam_g0, state)

    monkeypatch.setattr(nlp_mod.TunerNLP, "solve", flaky)
    res = st.solve(st.default_problem().ideal(), "pd", st.TuneSpec(multistart=1))
    assert calls["n"] == 5
    assert res.status == Status.OPTIMAL, res.message
    assert "feasible_first" in res.solver
