"""Step-response targets in the tuner (issue 18, items 2-3): posed on the sampled loop, proved, refused when bad."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from sim_linear import run as simulate

from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.model.controllers import get_controller
from sea_tune.model.problem import load_problem
from sea_tune.status import Status
from sea_tune.tuning.constraints import ConstraintKind
from sea_tune.tuning.formulation import CONSTRAINT_BUILDERS, gains_at, initial_grids, resolve
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec
from sea_tune.tuning.verify import check_all


@pytest.fixture(scope="module")
def prob():
    return load_problem(None)


def _cli(*args: str, tmp_path=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sea_tune.cli", *args], capture_output=True, text=True, timeout=600)


# ----------------------------------------------------------------- input


@pytest.mark.parametrize("kw", [{"overshoot_pct": -1.0}, {"overshoot_pct": math.nan}, {"overshoot_pct": 0.0},
                                {"overshoot_pct": math.inf}, {"settling_time_ms": -5.0}, {"rise_time_ms": math.nan},
                                {"settling_band": 0.0}, {"settling_band": 1.0}, {"settling_band": 1.5},
                                {"overshoot_pct": "5"}])
def test_bad_step_targets_are_refused_naming_the_field(kw):
    with pytest.raises(ParameterError, match="tune." + next(iter(kw))):
        TuneSpec(**kw)


@pytest.mark.parametrize("value", ["-1", "nan", "0"])
def test_cli_bad_overshoot_exits_2_with_one_line(value):
    r = _cli("solve", f"--overshoot-pct={value}")
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "overshoot_pct" in lines[0] and "Traceback" not in r.stderr


def _problem_with(tmp_path, extra: str) -> str:
    from importlib import resources

    text = resources.files("sea_tune.problems").joinpath("symbitron.toml").read_text("utf-8")
    assert "[tune]" not in text
    p = tmp_path / "p.toml"
    p.write_text(text + "\n[tune]\n" + extra + "\n")
    return str(p)


@pytest.mark.parametrize("extra, word", [("settling_band = 1.5", "settling_band"), ("settling_time_ms = 1.0", "unreachable"),
                                         ("rise_time_ms = 2.0", "unreachable"), ("settling_time_ms = 1e5", "beyond")])
def test_bad_settling_input_exits_2_with_one_line(tmp_path, extra, word):
    r = _cli("solve", "--problem", _problem_with(tmp_path, extra))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and word in lines[0], r.stderr


def test_an_ideal_overshoot_bound_is_proved_and_confirmed_by_scipy(prob):
    """On the ideal model the bound is posed by the exact discretisation of the continuous loop and proved; an
    independent response (scipy.signal.step of H from the law's polynomials, 20000 points) agrees."""
    from scipy import signal

    ideal = load_problem(None).ideal()
    res = solve(ideal, "cpid", TuneSpec(overshoot_pct=1.0))
    assert res.status is Status.OPTIMAL, res.message
    assert "overshoot" in res.binding
    pr = next(c for c in json.loads(res.to_json())["checks"] if c["name"] == "overshoot")["step_proof"]
    assert pr["certified"] and pr["overshoot_lower_pct"] <= pr["overshoot_upper_pct"] <= 1.0
    cl = get_controller("cpid").closed_loop(ideal.plant, res.gains)
    t = np.linspace(0.0, 0.5, 20001)
    _, y = signal.step(signal.lti(cl.h_num[::-1], cl.h_den[::-1]), T=t)
    yss = cl.h_num[0] / cl.h_den[0]
    os_sim = 100 * (np.max(y) / yss - 1)
    assert os_sim <= 1.0 and os_sim == pytest.approx(pr["overshoot_lower_pct"], abs=1e-4)


# ----------------------------------------------------------------- the posed problem


def test_the_step_target_is_one_more_constraint_of_the_builders(prob):
    r = resolve(prob, get_controller("cpid"), TuneSpec(overshoot_pct=10, settling_time_ms=400, rise_time_ms=20, robustness=0))
    kinds = [c.kind for c in r.constraints]
    assert kinds[-3:] == [ConstraintKind.STEP_OVERSHOOT, ConstraintKind.STEP_SETTLING, ConstraintKind.STEP_RISE]
    assert any(b.__name__ == "_step" for b in CONSTRAINT_BUILDERS)
    os_ = r.constraints[-3]
    assert os_.c == pytest.approx(1.10) and not os_.every_scenario
    g = initial_grids(r)
    T = prob.implementation.period_s
    k = g["overshoot"] / T
    assert np.all(np.diff(g["overshoot"]) > 0) and g["overshoot"][0] > 0
    assert np.sum(np.abs(k - np.round(k)) > 1e-6) > 0  # the inter-sample sub-grid
    assert g["settling_time"][0] == pytest.approx(0.4) and g["rise_time"].tolist() == [0.02]


def test_a_step_target_the_reference_misses_lifts_only_its_noise_budgets(prob):
    """The default noise budgets are the reference's peaks, and a robust solve's default |Z| bound its |Z|: where
    the reference overshoots more than the bound they are dropped (and said), the user's own stay, and a bound the
    reference meets keeps them."""
    cpid = get_controller("cpid")
    kinds = (ConstraintKind.NOISE, ConstraintKind.IMPEDANCE_EXCESS)

    def budgets(r):
        return {c.sensor or c.name: c.c for c in r.constraints if c.kind in kinds}

    os_ref = closed_loop(cpid, prob, resolve(prob, cpid, TuneSpec(robustness=0)).reference_gains).step_info().overshoot_pct
    kept = resolve(prob, cpid, TuneSpec(overshoot_pct=os_ref + 1))
    assert set(budgets(kept)) == {"torque", "motor_velocity", "impedance_excess"}
    assert "misses the step target" not in kept.reference_source
    lifted = resolve(prob, cpid, TuneSpec(overshoot_pct=5.0))
    assert budgets(lifted) == {} and f"it overshoots {os_ref:.3g} % > 5 %" in lifted.reference_source
    assert "tune.noise_asd_max" in lifted.reference_source and "tune.impedance_excess_db" in lifted.reference_source
    own = resolve(prob, cpid, TuneSpec(overshoot_pct=5.0, noise_asd_max={"motor_velocity": 0.01}, impedance_excess_db=6.0))
    assert list(budgets(own)) == ["motor_velocity", "impedance_excess"]
    assert budgets(own)["motor_velocity"] == pytest.approx((0.01 / prob.sensors.sigma("motor_velocity")) ** 2)
    assert budgets(own)["impedance_excess"] == pytest.approx(10 ** 0.6)


def _nlp_against_analysis(prob, terms_of, times: np.ndarray, knot_s: float | None) -> np.ndarray:
    """The NLP's symbolic step at a cpid design, evaluated, against the analysis' step of the same loop."""
    import casadi as ca

    ctrl = get_controller("cpid")
    r = resolve(prob, ctrl, TuneSpec(robustness=0) if prob.implementation else TuneSpec())
    y = ca.SX.sym("y", len(r.free))
    flat = dict(r.fixed)
    flat.update({n: ca.exp(y[i]) for i, n in enumerate(r.free)})
    ys, yss = terms_of(r, flat).step(times, knot_s)
    vals = {"KPo": 0.8, "KIo": 4.0, "KDo": 0.02, "KPi": 2.8, "KIi": 6.5}
    f = ca.Function("f", [y], [ys, yss])
    yv, sv = (np.asarray(a).ravel() for a in f(np.log([vals[n] for n in r.free])))
    loop = closed_loop(ctrl, prob, gains_at(r, vals))
    assert sv[0] == pytest.approx(loop.step_system.dc_gain, rel=1e-12)
    np.testing.assert_allclose(yv, loop.step_system.response(times), rtol=0, atol=1e-10 if knot_s else 1e-12)
    return yv


def test_the_nlp_step_response_is_the_analysis_one(prob):
    """The symbolic recursion (delta basis, ZOH plant, sub-grid) evaluated at a design equals the analysis' step."""
    from sea_tune.tuning.backends.ipopt.sampled_terms import SampledTerms

    times = np.concatenate([1e-3 * np.arange(1, 300), 1e-3 * (np.arange(80) + 0.37), [0.5123]])
    _nlp_against_analysis(prob, SampledTerms, times, None)


def test_the_reference_rise_check_is_the_constraints_own(prob):
    """The rise target is y(t) >= 0.9 y_ss at t from the step (dead time included), not the 10-90 % rise time:
    a time between the two is missed by the reference, and said so."""
    from sea_tune.tuning.step_targets import RISE_LEVEL, reference_misses

    loop = closed_loop(get_controller("cpid"), prob, resolve(prob, get_controller("cpid"), TuneSpec(robustness=0)).reference_gains)
    sys, info = loop.step_system, loop.step_info()
    t = np.linspace(0, 3e-3 * info.rise_time_ms, 30001)
    t90 = 1e3 * t[np.argmax(sys.response(t) >= RISE_LEVEL * sys.dc_gain)]
    assert info.rise_time_ms < t90
    between = 0.5 * (info.rise_time_ms + t90)
    said = reference_misses(TuneSpec(rise_time_ms=between), loop)
    assert len(said) == 1 and f"by {between:g} ms" in said[0]
    assert reference_misses(TuneSpec(rise_time_ms=t90 * 1.01), loop) == []


def test_a_loose_ideal_settling_target_widens_the_knots():
    """On the ideal loop the knots are 30 a reference peak time, widened so that a long target stays posable."""
    ideal = load_problem(None).ideal()
    r = resolve(ideal, get_controller("cpid"), TuneSpec(settling_time_ms=4000.0))
    con = r.constraints[-1]
    assert con.kind is ConstraintKind.STEP_SETTLING and con.times_s[0] == pytest.approx(4.0)
    assert con.knot_s == pytest.approx(4.0 / (0.9 * 1500)) and len(con.times_s) <= 1501


def test_the_nlp_ideal_step_response_is_the_analysis_one(prob):
    """The symbolic exact discretisation of the continuous loop (scaled Taylor exponentials, knots and off-knot
    times) evaluated at a design equals the analysis' step response of the ideal loop."""
    from sea_tune.tuning.backends.ipopt.terms import PolyTerms

    knot = 7e-4
    times = np.concatenate([knot * np.arange(0, 400), [0.01234, 0.2001]])
    yv = _nlp_against_analysis(prob.ideal(), PolyTerms, times, knot)
    assert np.ptp(yv) > 0.5  # a response, not a constant


# ----------------------------------------------------------------- verification


def _reference_case(prob):
    r0 = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0))
    ref = closed_loop(get_controller("cpid"), prob, r0.reference_gains)
    return r0, ref, ref.step_info().overshoot_pct


def test_the_reference_cpid_is_refused_one_percent_below_its_overshoot(prob):
    """The problem's Table 2 cascaded PID (the reference: its inner PI scaled to the implemented loop's 30 Hz) at
    the bound (its exact overshoot - 1 %) fails verification, and the reason is the proof's."""
    from sea_tune.analysis.step_proof import prove_step

    r0, ref, os_ref = _reference_case(prob)
    r = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, overshoot_pct=os_ref - 1.0))
    checks, stable = check_all(r, r.reference_gains)
    chk = next(c for c in checks if c.name == "overshoot")
    assert stable and not chk.ok and chk.slack < 0 and chk.violations  # the screen's cut: the peak's time
    peak_s = 1e-3 * ref.step_info().peak_time_ms
    assert min(abs(t - peak_s) for t in chk.violations) < 1e-3
    pr = prove_step(ref, os_ref - 1.0)
    assert not pr.certified and pr.overshoot_lower_pct > os_ref - 1.0 and "at least" in pr.reason


def test_a_nominal_overshoot_bound_is_proved_and_confirmed_by_an_independent_simulation(prob):
    res = solve(prob, "cpid", TuneSpec(robustness=0, overshoot_pct=10.0))
    assert res.status is Status.OPTIMAL, res.message
    d = json.loads(res.to_json())
    chk = next(c for c in d["checks"] if c["name"] == "overshoot")
    pr = chk["step_proof"]
    assert chk["ok"] and pr["certified"] and pr["overshoot_upper_pct"] <= 10.0
    assert "overshoot" in d["binding"]
    _confirm_by_simulation(prob, res, 10.0, pr)


def _confirm_by_simulation(prob, res, bound, proof):
    """tests/sim_linear (independent of the analysis) at the samples, and the analysis' exact response at 100x
    finer sampling between them: both below the bound, and inside the proof's enclosure."""
    loop = closed_loop(get_controller("cpid"), prob, res.gains)
    sim = simulate(loop, 400, tau_d=lambda k: np.ones(1), substeps=100)  # 0.4 s, past the peak, 100 points a sample
    y_sim = sim["tau_k_fine"].ravel()
    yss = loop.step_system.dc_gain
    fine = loop.step_system.response(np.arange(0, 1.0, loop.period_s / 100))
    os_fine = 100 * (fine.max() / yss - 1)
    assert 100 * (y_sim.max() / yss - 1) <= bound
    np.testing.assert_allclose(y_sim, loop.step_system.response(np.arange(y_sim.size) * loop.period_s / 100), atol=1e-9)
    assert os_fine <= bound and os_fine <= proof["overshoot_upper_pct"] + 1e-9
    assert os_fine >= proof["overshoot_lower_pct"] - 1e-5  # 100 points a sample: coarser than the proof's 1024 cells


def test_a_rise_time_target_is_proved_at_its_time(prob):
    from sea_tune.tuning.verify_step import step_check

    r = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, rise_time_ms=15.0))
    loop = closed_loop(get_controller("cpid"), prob, r.reference_gains)
    chk = step_check(r.constraints[-1], r, loop)
    assert chk.ok and chk.proof["value_lower"] >= 0.9 * chk.proof["steady_state_upper"]
    assert loop.step_info().rise_time_ms <= 15.0
    tight = replace(r.constraints[-1], times_s=(1e-3 * 0.5 * loop.step_info().rise_time_ms,))
    assert not step_check(tight, r, loop).ok


def test_a_settling_target_is_proved_by_prove_step(prob):
    from sea_tune.tuning.verify_step import step_check

    r = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, settling_time_ms=1500.0))
    loop = closed_loop(get_controller("cpid"), prob, r.reference_gains)  # settles in about 1230 ms
    chk = step_check(r.constraints[-1], r, loop)
    assert chk.ok and chk.proof["settling_upper"] <= 0.02
    r2 = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, settling_time_ms=600.0))
    bad = step_check(r2.constraints[-1], r2, loop)
    assert not bad.ok and bad.violations and min(bad.violations) >= 0.6


def test_the_reference_cpid_bound_is_then_met_by_a_certified_design(prob):
    """Fast sibling of the acceptance solve below: the nominal tuner at the reference's overshoot - 1 %."""
    _, _, os_ref = _reference_case(prob)
    res = solve(prob, "cpid", TuneSpec(robustness=0, overshoot_pct=os_ref - 1.0))
    assert res.status is Status.OPTIMAL, res.message
    chk = next(c for c in json.loads(res.to_json())["checks"] if c["name"] == "overshoot")
    assert chk["step_proof"]["certified"] and chk["step_proof"]["overshoot_upper_pct"] <= os_ref - 1.0


# ----------------------------------------------------------------- acceptance (tests/conftest.py ACCEPTANCE)


def _solve_json(*args: str) -> tuple[int, dict]:
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "solve", "--controller", "cpid", *args, "--json"],
                       capture_output=True, text=True, timeout=1200)
    return r.returncode, json.loads(r.stdout)


def test_acceptance_five_percent_on_the_default_problem(prob, tmp_path):
    """``sea-tune solve --controller cpid --overshoot-pct 5``: the reference overshoots 30 %, so its noise peaks
    set no budget; the robust solve is optimal, proved, and confirmed by the independent simulation. Held to the
    reference's motor-velocity noise peak, the same bound conflicts, and the message says with what."""
    rc, d = _solve_json("--overshoot-pct", "5")
    assert rc == 0 and d["status"] == "optimal", d["message"]
    assert "misses the step target" in d["reference"]["source"]
    pr = next(c for c in d["checks"] if c["name"] == "overshoot")["step_proof"]
    assert pr["certified"] and pr["overshoot_upper_pct"] <= 5.0
    from sea_tune.tuning.result import TuneResult

    _confirm_by_simulation(prob, TuneResult.from_dict(d), 5.0, pr)
    rc, d = _solve_json("--overshoot-pct", "5", "--problem",
                        _problem_with(tmp_path, "noise_asd_max = { motor_velocity = 0.001623 }"))
    assert rc == 1 and d["status"] == "infeasible"
    assert "conflict" in d["message"] and "torque step overshoot <= 5 %" in d["message"]
    assert "motor-velocity-noise ASD <= 0.001623" in d["message"]


def test_acceptance_the_reference_cpid_refused_then_tuned_robustly(prob):
    _, _, os_ref = _reference_case(prob)
    rc, d = _solve_json("--overshoot-pct", repr(os_ref - 1.0))
    assert rc == 0 and d["status"] == "optimal", d["message"]
    pr = next(c for c in d["checks"] if c["name"] == "overshoot")["step_proof"]
    assert pr["certified"] and pr["overshoot_upper_pct"] <= os_ref - 1.0


def _front(points: int) -> list[dict]:
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "pareto", "--controller", "cpid", "--x", "overshoot_pct",
                        "--y", "impedance_db", "--points", str(points), "--json"], capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, r.stderr[-2000:]
    pts = json.loads(r.stdout)["fronts"][0]["points"]
    assert len(pts) == points
    for p in pts:
        assert p["status"] == "optimal" and not p["dominated"] and p["x"] <= p["epsilon"]
        assert not any(q is not p and q["x"] <= p["x"] and q["y"] <= p["y"] and (q["x"] < p["x"] or q["y"] < p["y"]) for q in pts)
    return pts


def test_acceptance_overshoot_front_three_points():
    _front(3)


def test_acceptance_overshoot_front_ten_points():
    _front(10)


def test_a_step_targets_warm_cuts_are_times_a_continuation_carries(prob):
    """A front's warm-started point passes on its cuts by constraint; a step target's are times (s) on its grid."""
    from sea_tune.tuning.loop import carried_cuts
    from sea_tune.tuning.solve import _run_options

    r = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, overshoot_pct=10.0))
    opts = _run_options(r, None, {"overshoot": [0.0123, 0.4567]}, None)
    g = initial_grids(r, opts)
    assert {0.0123, 0.4567} <= set(g["overshoot"].tolist())
    assert carried_cuts(r, g)["overshoot"] == [0.0123, 0.4567]


def test_acceptance_overshoot_settling_and_rise_together(prob):
    res = solve(prob, "cpid", TuneSpec(robustness=0, overshoot_pct=15.0, settling_time_ms=300.0, rise_time_ms=20.0))
    assert res.status is Status.OPTIMAL, res.message
    proofs = {c["name"]: c["step_proof"] for c in json.loads(res.to_json())["checks"] if "step_proof" in c}
    assert set(proofs) == {"overshoot", "settling_time", "rise_time"} and all(p["certified"] for p in proofs.values())
    info = closed_loop(get_controller("cpid"), prob, res.gains).step_info()
    assert info.overshoot_pct <= 15.0 and info.settling_time_ms <= 300.0 and info.rise_time_ms <= 20.0


def test_the_table_2_gains_themselves_are_refused_one_percent_below_their_overshoot(prob):
    """The problem's [cpid] gains as they stand (Table 2: K_Pi 6, K_Ii 3; 63 Hz on the implemented loop)."""
    from sea_tune.analysis.step_proof import prove_step

    loop = closed_loop("cpid", prob)
    assert (loop.gains.KPi, loop.gains.KIi) == (6.0, 3.0)
    bound = loop.step_info().overshoot_pct - 1.0
    r = resolve(prob, get_controller("cpid"), TuneSpec(robustness=0, overshoot_pct=bound))
    checks, _ = check_all(r, loop.gains)
    assert not next(c for c in checks if c.name == "overshoot").ok
    pr = prove_step(loop, bound)
    assert not pr.certified and pr.overshoot_lower_pct > bound
