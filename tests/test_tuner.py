"""The optimisation tuner: acceptance of the default cpid problem, alpha paths, statuses, JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune.status import STATUSES
from sea_tune.tuning.result import TuneResult
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec

ROOT = Path(__file__).resolve().parents[1]
W_TRACK = 2 * np.pi * np.logspace(-3, 0, 400)  # up to 1 Hz
W_DENSE = 2 * np.pi * np.concatenate([[0.0], np.logspace(-4, 5, 20001)])


@pytest.fixture(scope="module")
def prob() -> st.Problem:
    return st.default_problem().ideal()


@pytest.fixture(scope="module")
def cpid(solved_cpid_ideal) -> TuneResult:
    return solved_cpid_ideal[1]


def test_cpid_default_meets_every_acceptance_figure(prob, cpid):
    assert cpid.status == "optimal" and cpid.success
    ref = st.closed_loop("cpid", prob)
    tuned = st.closed_loop("cpid", prob, cpid.gains)
    rep, rrep = cpid.report, st.summarize(ref, prob)
    assert rep.bandwidth_hz == pytest.approx(30.0, rel=1e-2)
    # "no higher" to the tuner's documented 2 ppm (REF_RTOL): 2e-5 dB, far below the printed digits
    rtol = 2e-6 + 1e-9
    assert rep.resonance_peak_db <= rrep.resonance_peak_db + 20 * math.log10(1 + rtol)
    for s in ("torque", "motor_velocity"):
        assert rep.noise_asd_peak[s]["asd"] <= rrep.noise_asd_peak[s]["asd"] * (1 + rtol)
    # |1 - H| no larger at any frequency up to 1 Hz (dense grid on top of the exact check)
    e_t, e_r = np.abs(1 - tuned.H(W_TRACK)), np.abs(1 - ref.H(W_TRACK))
    assert np.all(e_t <= e_r * (1 + rtol))
    # exactly certified passive, and the certificate agrees with a dense grid
    assert st.certify_controller(tuned.controller, prob.plant, cpid.gains).passive
    assert np.min(tuned.Z(W_DENSE).real) >= -1e-12
    # at least 3 dB lower mean |Z| over 0.1-10 Hz (log-spaced)
    f = np.logspace(-1, 1, 200)
    mean_db = lambda cl: float(np.mean(20 * np.log10(cl.Z.mag(2 * np.pi * f))))  # noqa: E731
    assert mean_db(ref) - mean_db(tuned) >= 3.0
    assert {"bandwidth", "passivity"} <= set(cpid.binding)
    assert all(c["ok"] for c in cpid.checks)


def test_one_impedance_figure(prob, cpid):
    """The objective, its impedance part and the report's impedance_db_mean are one number; a penalty is reported apart."""
    assert cpid.objective_parts == {"impedance_db": cpid.objective, "noise_penalty": 0.0}
    assert cpid.objective == pytest.approx(cpid.report.impedance_db_mean, abs=1e-12)
    pen = solve(prob, "cpid", TuneSpec(noise_weight=0.5))
    assert pen.status == "optimal", pen.message
    parts = pen.objective_parts
    assert parts["noise_penalty"] > 0 and parts["impedance_db"] + parts["noise_penalty"] == pytest.approx(pen.objective, abs=1e-12)
    assert parts["impedance_db"] == pytest.approx(pen.report.impedance_db_mean, abs=1e-12)
    assert TuneResult.from_dict(json.loads(pen.to_json())).objective_parts == parts


def test_deterministic(prob, cpid):
    again = solve(prob, "cpid")
    assert again.gains == cpid.gains
    assert again.objective == cpid.objective


@pytest.mark.parametrize("name", ["pd-dob", "fsft-dob", "pd-af", "fsft-af"])
@pytest.mark.parametrize(("method", "variant"), [("nlp", "sos"), ("convex", "sos"), ("convex", "lp")])
def test_alpha_from_tuner_equals_exact_alpha_max(prob, name, method, variant):
    res = solve(prob, name, TuneSpec(method=method, convex_passivity=variant))
    assert res.status == "optimal", res.message
    exact = st.analytic_gains(name, prob).alpha
    assert res.gains.alpha == pytest.approx(exact, abs=1e-3)
    assert res.gains.alpha <= exact * (1 + 1e-12)  # never past the exact limit
    assert res.certificate.passive
    assert "passivity" in res.binding


def test_reference_not_passive_yet_solve_certifies(tmp_path):
    path = ROOT / "problems" / "vallery_counterexample.toml"
    p = st.load_problem(path)
    g = p.cpid
    # Vallery's rules hold ...
    assert g.KPi > p.plant.inertia and g.KIi < 0.5 * g.KPi and g.KIo < 0.5 * g.KPo
    # ... but the exact certificate fails
    assert not st.certify_controller(st.get_controller("cpid"), p.plant, g).passive
    res = solve(p, "cpid")
    assert res.status == "optimal"
    assert res.certificate.passive and not res.reference.passive
    assert "NOT passive" in res.message
    from sea_tune.cli._format import format_solve

    assert "the reference is NOT passive" in format_solve(res)


def test_infeasible_spec_names_the_conflict(prob):
    # budgets from the problem's own 30 Hz design (the old default): a 300 Hz FSFt cannot meet them
    res = solve(prob, "fsft", TuneSpec(budgets="problem"), bandwidth_hz=300.0)
    assert res.status == "infeasible"
    assert "conflict" in res.message and "noise" in res.message
    assert res.gains is None


def test_constant_constraint_that_fails_is_infeasible(prob):
    # an add-on cannot change H, so a tighter resonance peak than its inner loop's is infeasible
    res = solve(prob, "pd-dob", TuneSpec(method="nlp", resonance_peak_db=0.5))
    assert res.status == "infeasible"
    assert "does not depend on the free gains" in res.message


def test_tuner_without_reference_uses_vallery_start(prob):
    from dataclasses import replace

    p = replace(prob, cpid=None)
    res = solve(p, "cpid")
    assert res.status == "optimal"
    assert "Vallery-style" in res.reference_source and "Vallery-style" in res.message


def test_json_round_trip(cpid, tmp_path):
    d = cpid.to_dict()
    text = json.dumps(d)
    back = TuneResult.from_dict(json.loads(text))
    assert back.gains == cpid.gains and back.status == cpid.status
    assert back.report == cpid.report
    assert back.to_dict() == d
    out = tmp_path / "r.json"
    cpid.write(out)
    assert json.loads(out.read_text()) == d
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left behind


def test_json_has_the_analyze_object(prob, cpid):
    d = cpid.to_dict()
    (ana,) = st.analyze(prob, ["cpid"]).to_dict()["controllers"]
    assert set(ana) <= set(d)
    for key in ("status", "objective", "solve_time_s", "binding"):
        assert key in d
    assert d["status"] in STATUSES


def test_warm_start(prob, cpid):
    res = solve(prob, "cpid", bandwidth_hz=31.0, warm_start=cpid)
    assert res.status == "optimal"
    assert res.report.bandwidth_hz == pytest.approx(31.0, rel=1e-3)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        (dict(free=["KX"]), r"tune\.free: unknown gain\(s\) \['KX'\] for cpid"),
        (dict(bounds={"KPo": [2.0, 1.0]}), r"tune\.bounds\.KPo must have low < high"),
        (dict(bounds={"KPi": [1.0, 2.0]}, free=["KPo"]), r"tune\.bounds names \['KPi'\], which are not free"),
        (dict(noise_asd_max={"output_acceleration": 0.1}), r"cpid does not use sensor\(s\) \['output_acceleration'\]"),
        (dict(method="gradient"), r"tune\.method must be one of auto, nlp, convex"),
        (dict(multistart=0), r"tune\.multistart must be an integer >= 1"),
    ],
)
def test_bad_specs(prob, spec, match):
    with pytest.raises(st.SeaTuneError, match=match):
        solve(prob, "cpid", TuneSpec(**spec))


def test_tune_table_in_problem_file(tmp_path):
    text = (ROOT / "problems" / "symbitron.toml").read_text() + "\n[tune]\nbandwidth_hz = 35.0\nmultistart = 2\n"
    path = tmp_path / "p.toml"
    path.write_text(text)
    p = st.load_problem(path).ideal()
    res = solve(p, "cpid")
    assert res.status == "optimal" and res.report.bandwidth_hz == pytest.approx(35.0, rel=1e-3)
    path.write_text(text + "colour = 'red'\n")
    with pytest.raises(st.ProblemFileError, match=r"unknown key\(s\) tune\.colour"):
        solve(st.load_problem(path).ideal(), "cpid")


def test_fsft_and_mrac_tune(prob):
    for name in ("fsft", "mrac", "pd"):
        res = solve(prob, name)
        assert res.status == "optimal", (name, res.message)
        assert res.report.bandwidth_hz == pytest.approx(30.0, rel=1e-3)
        # no worse than the analytic design it starts from (same 200-point band mean)
        assert res.report.impedance_db_mean <= st.summarize(st.closed_loop(name, prob), prob).impedance_db_mean + 1e-6


def test_cpid_convex_polish_keeps_certificate_and_does_not_lose(prob, cpid):
    res = solve(prob, "cpid", TuneSpec(method="convex"))
    assert res.status == "optimal" and res.certificate.passive
    assert res.objective <= cpid.objective + 1e-12
    assert "sequential SOCP" in res.solver["method"] and "polish" in res.solver
    # the polish moves only the outer gains
    assert (res.gains.KPi, res.gains.KIi) == (cpid.gains.KPi, cpid.gains.KIi)


def test_convex_method_rejects_what_it_cannot_do(prob):
    with pytest.raises(st.ParameterError, match=r'tune\.method = "convex" applies to'):
        solve(prob, "fsft", TuneSpec(method="convex"))


def test_addon_around_a_non_passive_inner_is_a_status_not_an_exception():
    p = st.load_problem(ROOT / "problems" / "vallery_counterexample.toml")
    res = solve(p, "cpid-dob")
    assert res.status == "infeasible" and "not passive" in res.message
    res = solve(p, "cpid-af", TuneSpec(passive=False))
    assert res.status in STATUSES


@pytest.mark.parametrize(
    ("warm", "match"),
    [
        ({"KP": "abc"}, r"warm_start\.KP must be a number"),
        ({"KP": float("nan")}, r"warm_start\.KP must be finite"),
        ({"KP": -1.0}, r"warm_start\.KP must be positive"),
        ([1, 2], r"warm_start must be a TuneResult or a dict"),
    ],
)
def test_bad_warm_starts(prob, warm, match):
    with pytest.raises(st.SeaTuneError, match=match):
        solve(prob, "pd", warm_start=warm)


def test_warm_start_from_a_failed_result_is_a_clear_error(prob):
    failed = solve(prob, "fsft", TuneSpec(budgets="problem"), bandwidth_hz=300.0)
    with pytest.raises(st.ParameterError, match="has no gains to start from"):
        solve(prob, "fsft", warm_start=failed)


@pytest.mark.parametrize(
    ("spec", "match"),
    [(dict(seed=-1), r"tune\.seed must be a non-negative integer"), (dict(free=()), r"tune\.free is empty")],
)
def test_more_bad_specs(spec, match):
    with pytest.raises(st.ParameterError, match=match):
        TuneSpec(**spec)


@pytest.mark.parametrize("name", ["cpid-dob", "cpid-af", "mrac-dob", "fsfm-af"])
def test_alpha_of_any_inner_controller_matches_exact_alpha_max(prob, name):
    res = solve(prob, name)
    assert res.status == "optimal", res.message
    exact = st.analytic_gains(name, prob).alpha
    assert res.gains.alpha == pytest.approx(exact, abs=1e-3)


@pytest.mark.parametrize(("name", "method"), [("cpid", "nlp"), ("pd-dob", "convex"), ("pd-dob", "nlp")])
def test_passivity_margin_is_met_on_its_band(prob, name, method):
    m = 0.02
    res = solve(prob, name, TuneSpec(passivity_margin=m, method=method))
    assert res.status == "optimal", res.message
    cl = st.closed_loop(name, prob, res.gains)
    f = np.logspace(-1, 1, 4001)  # the default margin band, 0.1-10 Hz
    assert np.min(cl.Z(2 * np.pi * f).real) >= m * (1 - 1e-9)
    assert "passivity_margin" in res.binding


@pytest.mark.parametrize(("seed", "multistart"), [(3, 1), (7, 4), (13, 8), (4, 16)])
def test_answer_does_not_depend_on_seed_or_starts_ideal(prob, cpid, seed, multistart):
    """Seeds 3 and 7 gave solver_error, 4 not_certified, and 8+ starts not_certified before (issue 8)."""
    from dataclasses import replace

    res = solve(prob, "cpid", replace(TuneSpec(), seed=seed, multistart=multistart))
    assert res.status == "optimal", res.message
    assert abs(res.objective - cpid.objective) <= 0.01
    info = res.solver
    assert info["starts"] == 5 + multistart - 1  # the start, 4 fixed Halton points, the seeded ones
    assert info["converged"] >= 1 and info["certified"] >= 1
    assert info["certified_objective_spread_db"] >= 0


@pytest.fixture(scope="module")
def impl_cpid(solved_cpid_default) -> TuneResult:
    return solved_cpid_default[1]


@pytest.mark.parametrize(("seed", "multistart"), [(3, 1), (7, 8)])
def test_answer_does_not_depend_on_seed_or_starts_implementation(impl_cpid, seed, multistart):
    from dataclasses import replace

    base = impl_cpid
    res = solve(st.default_problem(), "cpid", replace(TuneSpec(), seed=seed, multistart=multistart))
    assert base.status == res.status == "optimal", res.message
    assert abs(res.objective - base.objective) <= 0.01


@pytest.mark.parametrize(("name", "hz"), [("fsft", 10.0), ("pd", 40.0)])
def test_targets_users_ask_for(name, hz):
    """--bandwidth-hz F takes its budgets from the rule's reference design at F: the best F Hz loop."""
    res = solve(st.default_problem(), name, bandwidth_hz=hz)
    assert res.status == "optimal", res.message
    assert res.report.bandwidth_hz == pytest.approx(hz, rel=1e-3)
    assert f"bandwidth is {hz:g} Hz" in res.reference_source


def test_a_reference_that_misses_its_own_target_says_so():
    """The [cpid] gains scaled to 10 Hz sag 7 dB under it (leaky integrators): the words name that side too."""
    from sea_tune.design.reference import reference_design

    _, src = reference_design(st.get_controller("cpid"), st.default_problem(), 10.0)
    assert "misses the bandwidth target itself" in src and "Vallery-style" in src


def test_scenario_robust_tuning_holds_in_every_corner():
    """[tune] scenarios: every corner (delay 1 and 2 samples, stiffness -10 % and +10 %) stable and passive."""
    from dataclasses import replace

    from sea_tune.analysis.sampled import SampledLoop

    p = st.default_problem()
    sc = {"delay_samples": [1, 2], "stiffness": [-0.1, 0.1]}
    res = solve(p, "pd-dob", replace(TuneSpec(), scenarios=sc))
    assert res.status == "optimal", res.message
    loose = solve(p, "pd-dob", replace(TuneSpec(), scenarios={"delay_samples": [1]}))
    assert loose.status == "optimal"
    assert res.gains.alpha < loose.gains.alpha  # the corners cost alpha
    def corners(gains):
        out = []
        for n in (1, 2):
            for e in (-0.1, 0.1):
                # the spring is off; the controller (the DOB's nominal inverse) keeps the nominal model
                q = replace(p.with_plant_errors({"stiffness": e}), implementation=replace(p.implementation, delay_samples=n))
                loop = SampledLoop(st.get_controller("pd-dob"), q, gains)
                out.append((n, e, loop.stable and loop.passivity().passive))
        return out

    assert all(ok for *_, ok in corners(res.gains)), corners(res.gains)
    # the nominal-only alpha fails a corner (else this would not test the corners)
    assert not all(ok for *_, ok in corners(loose.gains))


def test_scenario_delay_is_limited():
    with pytest.raises(st.ParameterError, match="tune.scenarios.delay_samples must list whole numbers of samples from 0 to 100"):
        solve(st.default_problem(), "pd", TuneSpec(scenarios={"delay_samples": [1, 1000]}))


def test_scenarios_under_ideal_are_refused(prob):
    """The ideal path poses and verifies the nominal plant only: it must not claim scenarios it did not check."""
    with pytest.raises(st.ParameterError, match="tune.scenarios .stiffness. are tuned and certified on the implementation model only"):
        solve(prob, "pd-dob", TuneSpec(scenarios={"stiffness": [-0.5, 0.5]}))
