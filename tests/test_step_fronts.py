"""The step's figures as metrics of every front point and as swept axes (issue 18, item 4)."""

from __future__ import annotations

import math

import pytest

from sea_tune.analysis.summary import summarize
from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.fronts.metrics import POINT_METRICS, get_metric, report_metrics
from sea_tune.model.problem import load_problem


def test_report_metrics_carry_the_step_figures():
    prob = load_problem(None)
    loop = closed_loop("pd", prob)
    m = report_metrics(summarize(loop, prob), None)
    info = loop.step_info()
    assert m["overshoot_pct"] == info.overshoot_pct
    assert m["settling_time_ms"] == info.settling_time_ms


def test_an_older_report_without_step_figures_reads_as_nan():
    prob = load_problem(None)
    rep = summarize(closed_loop("pd", prob), prob)
    from dataclasses import replace

    m = report_metrics(replace(rep, step={}), None)
    assert all(math.isnan(m[k]) for k in POINT_METRICS)


@pytest.mark.parametrize("name", POINT_METRICS)
def test_step_metrics_are_axes_swept_as_the_tuners_bound(name):
    from sea_tune.fronts.plan import _bounded, lift, preflight

    m = get_metric(name, "--x")
    assert m.bound == name and m.better == "lower"
    plan = preflight(None, "cpid", name, "impedance_db", 3)
    assert plan.axes.swept.name == name
    sw = plan.sweeps[0]
    assert getattr(sw.anchors["loud"], name) is None  # the loud anchor: the bound lifted
    pt = _bounded(lift(sw.spec, sw.ctrl, m), m, 12.0)
    assert getattr(pt.spec, name) == 12.0 and pt.bound == {name: 12.0}


def test_the_default_overshoot_range_runs_below_the_unbounded_design():
    from types import SimpleNamespace

    from sea_tune.fronts.plan import STEP_RANGE, _default_range, preflight

    plan = preflight(None, "cpid", "overshoot_pct", "impedance_db", 3)
    loud = SimpleNamespace(metrics_or_none={"overshoot_pct": 18.9})
    lo, hi = _default_range(plan, plan.axes.swept, {"loud": loud}, None)
    assert (lo, hi) == pytest.approx((STEP_RANGE * 18.9, 18.9))


@pytest.mark.parametrize("name", POINT_METRICS)
def test_step_axes_need_the_implementation_model(name):
    from sea_tune.fronts.plan import preflight

    prob = load_problem(None).ideal()
    with pytest.raises(ParameterError, match="implementation model only"):
        preflight(prob, "cpid", name, "impedance_db", 3)
