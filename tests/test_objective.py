"""Issue 16, item 4: ``tune.objective = "max_db"`` and the ``tune.impedance_excess_db`` constraint.

The worst |Z| and the excess over the reference are recomputed here from the closed loops on grids of
their own (not the tuner's nodes), so that the NLP's epigraph and its excess rows are checked two ways.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.model.controllers import get_controller
from sea_tune.tuning.constraints import ConstraintKind
from sea_tune.tuning.formulation import max_nodes, objective_parts, resolve
from sea_tune.tuning.spec import TuneSpec
from sea_tune.units import TWO_PI


def _db(prob, gains, f_hz):
    """20 log10 |Z| at ``f_hz`` on the problem's model."""
    return 20 * np.log10(closed_loop(get_controller("cpid"), prob, gains).Z.mag(TWO_PI * np.asarray(f_hz, float)))


@pytest.fixture(scope="module")
def max_db_ideal():
    """The default problem's ideal model, tuned for the worst |Z| (one solve, about 5 s)."""
    prob = st.default_problem().ideal()
    return prob, st.solve(prob, "cpid", TuneSpec(objective="max_db"))


def test_max_db_lowers_the_worst_impedance_below_the_mean_optimum(max_db_ideal, solved_cpid_ideal):
    prob, res = max_db_ideal
    _, mean = solved_cpid_ideal
    assert res.status == "optimal" and mean.status == "optimal"
    lo, hi = prob.analysis.impedance_band_hz
    fine = np.geomspace(lo, hi, 4001)
    worst_max, worst_mean = float(np.max(_db(prob, res.gains, fine))), float(np.max(_db(prob, mean.gains, fine)))
    assert worst_max <= worst_mean - 0.1  # the mean optimum's worst |Z| is 20.18 dB, the max optimum's 20.00 dB
    # ... and its mean |Z| is no better than the mean optimum's: each objective wins its own figure
    assert res.report.impedance_db_mean >= mean.report.impedance_db_mean
    # the reported objective is the worst on the max's nodes (band ends included), within the fine grid's
    r = resolve(prob, get_controller("cpid"), TuneSpec(objective="max_db"))
    nodes = max_nodes(r)
    assert nodes[0] == lo and nodes[-1] == hi
    assert res.objective_parts == {"impedance_db_max": pytest.approx(float(np.max(_db(prob, res.gains, nodes))), abs=1e-12),
                                   "noise_penalty": 0.0}
    assert res.objective == pytest.approx(worst_max, abs=0.02)


def test_max_db_is_ranked_by_the_same_objective(max_db_ideal):
    """Verification and the multi-start compare candidates by the worst |Z|: objective_parts at the answer is the
    result's objective, and the mean objective of the same gains is another (smaller) figure."""
    prob, res = max_db_ideal
    r = resolve(prob, get_controller("cpid"), TuneSpec(objective="max_db"))
    assert objective_parts(r, res.gains)["impedance_db_max"] == res.objective
    r_mean = replace(r, spec=replace(r.spec, objective="mean_db"))
    assert objective_parts(r_mean, res.gains)["impedance_db"] < res.objective - 5


def test_max_db_on_the_implementation_model_nominal():
    """The epigraph on the sampled loop (robustness 0): certified, and its worst |Z| below the nominal mean optimum's
    (the golden file's gains, README: 3.043 dB mean)."""
    prob = st.default_problem()
    res = st.solve(prob, "cpid", TuneSpec(objective="max_db", robustness=0.0))
    assert res.status == "optimal"
    rec = json.loads((Path(__file__).parent / "golden" / "solve_cpid_nominal.json").read_text())["output"]
    mean = get_controller("cpid").gains_from_dict(rec["gains"])
    fine = np.geomspace(*prob.analysis.impedance_band_hz, 2001)
    assert float(np.max(_db(prob, res.gains, fine))) < float(np.max(_db(prob, mean, fine))) - 0.2  # 24.63 against 24.96 dB


def test_excess_constraint_holds_on_a_fine_grid_and_binds():
    """``impedance_excess_db = 2`` on the ideal model, where the mean optimum exceeds the reference by 2.3 dB:
    the answer meets it at every frequency of a fine grid, at its bound, and reports it."""
    prob = st.default_problem().ideal()
    res = st.solve(prob, "cpid", TuneSpec(impedance_excess_db=2.0))
    assert res.status == "optimal"
    assert "impedance_excess" in res.binding
    lo, hi = prob.analysis.impedance_band_hz
    fine = np.geomspace(lo, hi, 20001)
    ref = resolve(prob, get_controller("cpid"), TuneSpec()).reference_gains
    excess = _db(prob, res.gains, fine) - _db(prob, ref, fine)
    assert float(np.max(excess)) <= 2.0 + 1e-9
    assert float(np.max(excess)) >= 2.0 - 1e-3  # binding: at the bound somewhere
    ex = res.impedance_excess
    assert ex["bound_db"] == pytest.approx(2.0, abs=1e-12) and ex["within_bound"] is True
    assert ex["max_db"] == pytest.approx(float(np.max(excess)), abs=1e-4)
    assert abs(ex["at_hz"] - fine[int(np.argmax(excess))]) < 0.05 * ex["at_hz"]
    assert next(c for c in res.checks if c["name"] == "impedance_excess")["ok"]


def test_excess_constraint_defaults():
    """Posed at 0 dB by default in a robust solve; not posed at robustness 0 (nominal optima unchanged), nor on the
    ideal model, unless given; ``false`` poses none; a negative bound asks to beat the reference."""
    cpid = get_controller("cpid")
    prob = st.default_problem()

    def excess(p, **kw):
        cons = [c for c in resolve(p, cpid, TuneSpec(**kw)).constraints if c.kind is ConstraintKind.IMPEDANCE_EXCESS]
        return [10 * math.log10(c.c) for c in cons]

    assert excess(prob) == [pytest.approx(20 * math.log10(1 + 2e-6), abs=1e-12)]  # 0 dB and the reference's slack
    assert excess(prob, robustness=0.0) == []
    assert excess(prob.ideal()) == []
    assert excess(prob, robustness=0.0, impedance_excess_db=1.5) == [pytest.approx(1.5)]
    assert excess(prob.ideal(), impedance_excess_db=-3.0) == [pytest.approx(-3.0)]
    assert excess(prob, impedance_excess_db=False) == []
    for bad in (math.nan, math.inf, True, "0"):
        with pytest.raises(ParameterError, match="tune.impedance_excess_db must be"):
            TuneSpec(impedance_excess_db=bad)
    with pytest.raises(ParameterError, match="tune.objective must be one of mean_db, max_db, got 'worst'"):
        TuneSpec(objective="worst")


def test_a_negative_excess_names_the_constraint_when_infeasible():
    """Beating the reference by 20 dB everywhere cannot be done: the infeasibility names tune.impedance_excess_db."""
    prob = st.default_problem().ideal()
    res = st.solve(prob, "cpid", TuneSpec(impedance_excess_db=-20.0, multistart=1))
    assert res.status == "infeasible"
    assert "tune.impedance_excess_db" in res.message
    assert "|Z| at most -20 dB above the reference's" in res.message


def test_the_convex_path_refuses_what_it_does_not_pose():
    """method = "convex" refuses max_db and an impedance excess in one line; "auto" takes the NLP instead."""
    prob = st.default_problem().ideal()
    for kw, needle in (({"objective": "max_db"}, 'poses no tune.objective but "mean_db"'),
                       ({"impedance_excess_db": 0.0}, "poses no tune.impedance_excess_db")):
        with pytest.raises(ParameterError, match=needle):
            st.solve(prob, "pd-dob", TuneSpec(free=("alpha",), method="convex", **kw))
    from sea_tune.tuning.backends import choose

    r = resolve(prob, get_controller("pd-dob"), TuneSpec(free=("alpha",), objective="max_db"))
    assert [b.method for b in choose(r)] == ["nlp"]
    r = resolve(prob, get_controller("pd-dob"), TuneSpec(free=("alpha",)))
    assert [b.method for b in choose(r)] == ["convex"]
