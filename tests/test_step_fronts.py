"""The step's figures as metrics of every front point (issue 18, item 4), not (yet) as axes."""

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
def test_step_metrics_are_not_axes_yet(name):
    with pytest.raises(ParameterError, match="cannot be an axis yet"):
        get_metric(name, "--x")
