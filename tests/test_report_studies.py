"""Reports of the studies (issue 19): a front's points linked to their rows, a robustness study, a bench run.

Each is built through the API from a small study, and every figure's axes
must say their units; the lines are checked against the results' data.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import sea_tune as st  # noqa: E402
from sea_tune.report.assemble import build_report  # noqa: E402
from sea_tune.report.tables import point_id  # noqa: E402

UNIT = re.compile(r"\(.+\)")


def check_axes(rep, names):
    assert [f.name for f in rep.figures] == list(names)
    for f in rep.figures:
        for ax in f.figure.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert UNIT.search(label), (f.name, label)


def test_a_fronts_report_links_every_marker_to_its_row():
    prob = st.default_problem().ideal()
    fr = st.front(prob, ["pd-dob"], x="noise_rms", y="impedance_db", points=3)
    rep = build_report(fr, prob)
    check_axes(rep, ["fronts"])
    page = rep.html()
    certified = [i for i, p in enumerate(fr.curves[0].points) if p.certified]
    assert certified
    rows = set(re.findall(r'<tr id="([^"]+)"', page))
    assert rows == {point_id("pd-dob", i) for i in range(len(fr.curves[0].points))}
    links = re.findall(r'<a xlink:href="#([^"]+)"', page)
    assert sorted(links) == sorted(point_id("pd-dob", i) for i in certified)  # each a row of the page, none to itself
    assert "_blank" not in page
    hover = re.findall(r'<a xlink:href="#([^"]+)"><title>([^<]+)</title>', page)
    assert len(hover) == len(links) and all(t.startswith(f"point: pd-dob #{i[len('point-pd-dob-'):]};") for i, t in hover)
    ax = rep.figure("fronts").axes[0]
    marks = {ln.get_gid(): ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith("marker-")}
    for i in certified:
        p = fr.curves[0].points[i]
        ln = marks["marker-" + point_id("pd-dob", i)]
        assert (ln.get_xdata()[0], ln.get_ydata()[0]) == (p.x, p.y) and ln.get_url() == "#" + point_id("pd-dob", i)


def test_a_robustness_report_draws_the_spread_and_the_worst_plant():
    prob = st.default_problem().ideal()
    rob = st.robustness(prob, "fsft", errors={"inertia": 0.1, "stiffness": 0.1}, samples=3)
    rep = build_report(rob, prob)
    check_axes(rep, ["spread", "worst_impedance"])
    spread = rep.figure("spread").axes[0]
    drawn = sorted(x for ln in spread.get_lines() for x in ln.get_xdata())
    assert drawn == sorted(c.bandwidth_hz for c in rob.cases)  # every plant, the nominal one once
    worst = rob.worst_margin["errors"]
    p = prob.plant
    from dataclasses import replace

    varied = replace(prob, plant=replace(p, **{k: getattr(p, k) * (1 + e) for k, e in worst.items()}))
    loop = st.closed_loop("fsft", varied, st.get_controller("fsft").gains_from_dict(rob.gains))
    ln = [ln for ln in rep.figure("worst_impedance").axes[0].get_lines() if ln.get_label().startswith("worst plant")][0]
    np.testing.assert_allclose(ln.get_ydata(), np.abs(loop.response(ln.get_xdata()).Z), rtol=1e-12)


def test_a_simulation_report_draws_the_run():
    prob = st.default_problem()
    from sea_tune.bench.experiments import simulate

    sim = simulate("impact", "fsfm", prob)
    rep = build_report(sim, prob)
    check_axes(rep, ["impact"])
    from sea_tune.report.studies import envelope

    v = rep.figure("impact").axes[0].get_lines()[0]
    y = sim.log["theta_dot"]
    np.testing.assert_array_equal(v.get_ydata(), envelope(sim.log["time_s"], y)[1])  # every sample, or every extreme
    assert (v.get_ydata().max(), v.get_ydata().min()) == (y.max(), y.min())
    assert "rebound_ratio" in rep.markdown()
