"""Robustness to plant error, against a dense corner-and-sample check written independently.

The independent check evaluates each varied plant's loop from the block
diagram (``tests/blockdiagram.py``: python-control blocks, numpy linear
algebra at each frequency) on dense grids, and its stability from the roots
of ``1 + L`` with L the loop broken at the motor torque built from
python-control transfer functions. Nothing of sea_tune's loop algebra,
certificate or metrics is used.
"""

from __future__ import annotations

import math
import subprocess
import sys

import blockdiagram as bd
import control
import numpy as np
import pytest

import sea_tune as st

ERRORS = {"inertia": 0.1, "stiffness": 0.1}
F = np.logspace(-3, 5, 2401)  # Hz


def _plant(problem, errs):
    p = problem.plant
    return (p.inertia * (1 + errs.get("inertia", 0.0)), p.damping * (1 + errs.get("damping", 0.0)),
            p.stiffness * (1 + errs.get("stiffness", 0.0)))


def _stable(name, g, plant):
    """All roots of the numerator of 1 + L in the open left half-plane (python-control algebra only)."""
    j, b, k = plant
    s = control.tf("s")
    M, K = control.tf([1.0], [j, b]), control.tf([k], [1.0, 0.0])
    if name == "fsft":  # tau_m = (1 + KP) tau_d - (KP + KD s) tau_k
        L = M * K * (1 + g["KP"] + g["KD"] * s)
    elif name == "cpid":  # tau_m = G_PI (G_PID (tau_d - tau_k) - qdot)
        Gpi, Gpid = g["KPi"] + g["KIi"] / s, g["KPo"] + g["KIo"] / s + g["KDo"] * s
        L = M * Gpi * (1 + Gpid * K)
    else:
        raise KeyError(name)
    num, den = np.polyadd(L.num[0][0], L.den[0][0]), L.den[0][0]
    roots = np.roots(np.trim_zeros(num, "f"))
    return bool(np.all(roots.real < 0)), den


def _independent(name, g, plant):
    """Stable, min Re Z (and where), bandwidth and peak of one plant, from the block diagram on a dense grid."""
    stable, _ = _stable(name, g, plant)
    w = 2 * math.pi * F
    cl = bd.closed_loop(name, g, plant, w)
    re_z = cl["Z"].real
    i = int(np.argmin(re_z))
    if 0 < i < F.size - 1:  # refine between the neighbours of the grid minimum
        fz = np.linspace(F[i - 1], F[i + 1], 401)
        rz = bd.closed_loop(name, g, plant, 2 * math.pi * fz)["Z"].real
        re_min, re_hz = float(rz.min()), float(fz[int(np.argmin(rz))])
    else:
        re_min, re_hz = float(re_z[i]), float(F[i])
    h0 = abs(bd.closed_loop(name, g, plant, np.array([1e-9]))["H"][0])
    mag = np.abs(cl["H"]) / h0
    below = np.nonzero(mag < 1 / math.sqrt(2))[0]
    lo, hi = F[below[0] - 1], F[below[0]]
    for _ in range(45):  # bisection of the first -3 dB crossing
        mid = 0.5 * (lo + hi)
        m = abs(bd.closed_loop(name, g, plant, np.array([2 * math.pi * mid]))["H"][0]) / h0
        lo, hi = (mid, hi) if m >= 1 / math.sqrt(2) else (lo, mid)
    k = int(np.argmax(mag))
    fk = np.linspace(F[max(k - 1, 0)], F[k + 1], 401)
    pk = max(np.abs(bd.closed_loop(name, g, plant, 2 * math.pi * fk)["H"]) / h0)
    return {"stable": stable, "min_re_z": re_min, "min_re_z_hz": re_hz, "bandwidth_hz": 0.5 * (lo + hi),
            "peak_db": 20 * math.log10(max(pk, mag[k]))}


@pytest.fixture(scope="module", params=["fsft", "cpid"])
def study(request):
    prob = st.default_problem().ideal()
    name = request.param
    rep = st.robustness(prob, name, None, ERRORS, samples=6, corners=True, seed=1)
    return prob, name, rep


def test_each_plant_matches_the_independent_check(study):
    prob, name, rep = study
    g = rep.gains
    assert len(rep.cases) == 1 + 4 + 6 and rep.cases[0].kind == "nominal"
    for c in rep.cases:
        ind = _independent(name, g, _plant(prob, c.errors))
        assert c.stable == ind["stable"]
        assert c.bandwidth_hz == pytest.approx(ind["bandwidth_hz"], rel=1e-6)
        assert c.peak_db == pytest.approx(ind["peak_db"], abs=1e-4)
        # the dense grid finds min Re Z to its resolution; the verdict agrees away from a touching zero
        assert c.min_re_z == pytest.approx(ind["min_re_z"], rel=1e-3, abs=1e-5)  # Re Z -> 0 as f -> inf: 1e-6 at the grid top
        if abs(ind["min_re_z"]) > 1e-5:
            assert c.passive == (ind["stable"] and ind["min_re_z"] >= 0)


def test_spreads_fractions_and_worst_cases_match_a_dense_check(study):
    prob, name, rep = study
    g = rep.gains
    ind = {tuple(sorted(c.errors.items())): _independent(name, g, _plant(prob, c.errors)) for c in rep.cases}
    # the report's figures, recomputed from the independent per-plant values
    stable = [v for v in ind.values() if v["stable"]]
    assert rep.stable_fraction == len(stable) / len(ind)
    assert rep.bandwidth_hz[0] == pytest.approx(min(v["bandwidth_hz"] for v in stable), rel=1e-6)
    assert rep.bandwidth_hz[1] == pytest.approx(max(v["bandwidth_hz"] for v in stable), rel=1e-6)
    assert rep.peak_db[0] == pytest.approx(min(v["peak_db"] for v in stable), abs=1e-4)
    assert rep.peak_db[1] == pytest.approx(max(v["peak_db"] for v in stable), abs=1e-4)
    worst = min(stable, key=lambda v: v["min_re_z"])
    assert rep.worst_margin["min_re_z"] == pytest.approx(worst["min_re_z"], rel=1e-3, abs=1e-5)
    # a dense 4 x 4 grid of the box: the study's plants lie inside its spread and span it to 0.1 %
    dense = [_independent(name, g, _plant(prob, {"inertia": a, "stiffness": b}))
             for a in np.linspace(-0.1, 0.1, 4) for b in np.linspace(-0.1, 0.1, 4)]
    for key, spread in (("bandwidth_hz", rep.bandwidth_hz), ("peak_db", rep.peak_db)):
        vals = [d[key] for d in dense if d["stable"]]
        lo, hi = min(vals), max(vals)
        slack = 1e-6 * abs(hi) + (1e-4 if key == "peak_db" else 0.0)
        assert lo - slack <= spread[0] and spread[1] <= hi + slack, (key, spread, lo, hi)
        assert spread[0] - lo <= 1e-3 * abs(hi) + slack and hi - spread[1] <= 1e-3 * abs(hi) + slack, (key, spread, lo, hi)
    assert rep.stable_fraction == 1.0 and all(d["stable"] for d in dense)
    assert (rep.passive_fraction == 1.0) == all(d["min_re_z"] >= -1e-9 for d in dense)
    worst_dense = min(d["min_re_z"] for d in dense)
    assert rep.worst_margin["min_re_z"] >= worst_dense - 1e-5  # the worst of the box is no better than the study's worst


def test_report_round_trips_and_cli(tmp_path):
    prob = st.default_problem().ideal()
    rep = st.robustness(prob, "fsft", None, {"stiffness": 0.2}, samples=2)
    back = st.RobustnessReport.from_dict(rep.to_dict())
    assert back.to_dict() == rep.to_dict()
    with pytest.raises(st.SeaTuneError, match="errors.stiffness must be a relative error between 0 and 1"):
        st.robustness(prob, "fsft", None, {"stiffness": 1.5})
    with pytest.raises(st.SeaTuneError, match="unknown or no parameter"):
        st.robustness(prob, "fsft", None, {"mass": 0.1})
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "robust", "--controller", "fsft", "--ideal", "--samples", "2", "--json"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads(r.stdout)
    assert doc["stable_fraction"] == 1.0 and len(doc["cases"]) == 1 + 4 + 2
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "robust", "--controller", "fsft", "--error-pct", "150"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--error-pct" in r.stderr
