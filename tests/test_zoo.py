"""The actuator zoo (``problems/zoo``): reference designs for any actuator, a spec that the reference meets.

Issue 16: every controller gets a reference design with no ``[cpid]`` table,
the default budgets come from that same reference (so it is a feasible point
of the default spec, proved by the tuner's own verification), and a target no
design can meet is said before solving, with its figures. The full zoo x
controller grid is the acceptance tier (``tests/conftest.py``); the fast tier
runs a few actuators that span the sizes, rates and target ratios.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

import sea_tune as st
from sea_tune.errors import PhysicalLimitError

ROOT = Path(__file__).resolve().parent.parent
ZOO = sorted((ROOT / "problems" / "zoo").glob("*.toml"))
CONTROLLERS = ("cpid", "pd-dob", "pd", "fsft-af")
#: one actuator per corner of the zoo: the smallest at half its natural frequency (1 kHz), the issue's ankle SEA
#: (1.6 x, 1 kHz), and the stiffest at 4 kHz
FAST = ("finger_haptic", "issue16_ankle", "valkyrie_rotary")


def _zoo(name: str) -> Path:
    return ROOT / "problems" / "zoo" / f"{name}.toml"


def test_the_zoo_spans_the_sizes_rates_and_targets_asked_for():
    """At least 12 actuators: inertia 1e-3 to 5 kg m^2, stiffness 5 to 20,000 N m/rad, targets 0.5 to 4 x f_n,
    1, 2 and 4 kHz, and no [cpid] table; each cites its source."""
    probs = [st.load_problem(p) for p in ZOO]
    assert len(probs) >= 12
    j = [p.plant.inertia for p in probs]
    k = [p.plant.stiffness for p in probs]
    ratio = [p.target.bandwidth_hz / (p.plant.omega_n / (2 * math.pi)) for p in probs]
    assert min(j) == pytest.approx(1e-3) and max(j) == pytest.approx(5.0)
    assert min(k) == pytest.approx(5.0) and max(k) == pytest.approx(20000.0)
    assert min(ratio) == pytest.approx(0.5, abs=0.01) and max(ratio) == pytest.approx(4.0, abs=0.01)
    assert {p.implementation.sample_hz for p in probs} == {1000.0, 2000.0, 4000.0}
    assert all(p.cpid is None for p in probs)
    for path in ZOO:  # the source in the description and in a comment
        import tomllib

        text = path.read_text()
        assert len(tomllib.loads(text)["description"]) > 40 and "# Source: " in text and "# Figures: " in text


def _analyzes(name: str) -> None:
    from sea_tune.cli.main import main

    assert main(["analyze", "--problem", str(_zoo(name))]) == 0


@pytest.mark.parametrize("name", FAST)
def test_every_zoo_file_analyzes(name):
    _analyzes(name)


@pytest.mark.parametrize("name", [p.stem for p in ZOO if p.stem not in FAST])
def test_every_zoo_file_analyzes_on_the_whole_zoo(name):
    _analyzes(name)


def _reference_is_feasible(name: str, controller: str) -> None:
    """The reference design satisfies every constraint of the default spec on the resolved problem (the tuner's own
    proofs, as :func:`sea_tune.tuning.solve.solve` verifies an answer), or resolve says no design can meet the target."""
    from sea_tune.tuning.formulation import resolve
    from sea_tune.tuning.spec import spec_from_problem
    from sea_tune.tuning.verify import verification

    prob = st.load_problem(_zoo(name))
    try:
        r = resolve(prob, st.get_controller(controller), spec_from_problem(prob))
    except PhysicalLimitError as exc:
        assert "Hz" in str(exc)  # a physical reason, with figures
        return
    checks, stable = verification(r).check_all(r, r.reference_gains)
    failed = [(c.name, c.slack) for c in checks if not c.ok] + ([] if stable else [("stability", None)])
    if (name, controller) in NOT_ROBUST_REFERENCES:
        if not failed:
            pytest.fail("the reference is robust now: drop it from NOT_ROBUST_REFERENCES")
        pytest.xfail(NOT_ROBUST_REFERENCES[(name, controller)])
    assert not failed, f"{name} {controller}: the reference ({r.reference_source}) misses {failed}"


#: references the robust default box breaks (a known limit, said in the README): the tuner still finds a robust design
#: (none now: the derived cascaded PID backs its inner loop off until every scenario passes)
NOT_ROBUST_REFERENCES: dict[tuple[str, str], str] = {}


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("name", FAST)
def test_reference_is_feasible_for_the_default_spec(name, controller):
    _reference_is_feasible(name, controller)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("name", [p.stem for p in ZOO if p.stem not in FAST])
def test_reference_is_feasible_for_the_default_spec_on_the_whole_zoo(name, controller):
    _reference_is_feasible(name, controller)


@pytest.mark.parametrize(("name", "controller"), [("issue16_ankle", "cpid"), ("issue16_ankle", "pd-dob"),
                                                   ("finger_haptic", "pd"), ("valkyrie_rotary", "fsft-af")])
def test_reduced_zoo_solves_are_optimal(name, controller):
    """The issue's failures (cpid exited 2, pd-dob was infeasible on the ankle SEA) and two other corners of the
    zoo: the default solve is optimal (the whole grid is ``benchmarks/bench_zoo.py``)."""
    res = st.solve(st.load_problem(_zoo(name)), controller)
    assert res.status == "optimal", res.message


def test_cascaded_pid_without_a_table_is_derived_where_vallery_fails():
    """The ankle SEA: no Vallery-style design reaches 20 Hz (its inner loop would run at 0.7 Hz); a derived one does."""
    from sea_tune.design.reference import cpid_rules, reference_design

    prob = st.load_problem(_zoo("issue16_ankle"))
    words = [w for _, w in cpid_rules(prob.ideal())]
    assert words and not words[0].startswith("Vallery") and "derived" in words[0]
    gains, src = reference_design(st.get_controller("cpid"), prob)
    assert "derived cascaded PID" in src and "bandwidth is 20 Hz" in src
    assert gains.KIi == pytest.approx(0.5 * gains.KPi) and gains.KIo == pytest.approx(0.5 * gains.KPo)  # Vallery's limits
    assert gains.KPi > prob.plant.inertia


def test_negative_kp_says_the_loop_softens_the_spring():
    """Below the natural frequency the PD rule's K_P = w_d^2 / w_n^2 - 1 < 0: kept, and said what it means."""
    from sea_tune.design.reference import reference_design

    prob = st.load_problem(_zoo("issue16_ankle"))
    for name in ("pd", "pd-dob"):
        gains, src = reference_design(st.get_controller(name), prob)
        kp = gains.inner.KP if name == "pd-dob" else gains.KP
        assert kp < 0
        assert src.count("softens the spring") == 1 and f"{prob.plant.stiffness * (1 + kp):.4g}" in src


def test_addon_budgets_come_from_the_reference_itself():
    """pd-dob on the ankle SEA: the peak budget was the inner loop's alone (0.484 dB), below the reference's own
    0.97 dB; now it is the reference's, so the start is feasible."""
    from sea_tune.tuning.formulation import resolve
    from sea_tune.tuning.spec import spec_from_problem

    prob = st.load_problem(_zoo("issue16_ankle"))
    r = resolve(prob, st.get_controller("pd-dob"), spec_from_problem(prob))
    from sea_tune.analysis.metrics import resonance_peak_db_numeric
    from sea_tune.tuning.formulation import REF_TOL_DB

    peak = next(c for c in r.constraints if c.name == "resonance_peak")
    own = resonance_peak_db_numeric(st.closed_loop("pd-dob", prob, r.reference_gains).H, prob.implementation.nyquist_hz * (1 - 1e-6))
    assert 10 * math.log10(peak.c) == pytest.approx(own + REF_TOL_DB, abs=1e-9)
    assert 10 * math.log10(peak.c) > 0.8  # not the inner loop's alone (0.484 dB)
    assert r.tracking_gains == r.reference_gains


def test_a_physical_limit_exits_1_before_solving(monkeypatch, capsys):
    """No cascaded PID rule reaches the target: the CLI says why with figures, status infeasible, exit 1 (not 2)."""
    import json

    from sea_tune.cli.main import main
    from sea_tune.design import reference

    monkeypatch.setattr(reference, "cpid_rules", lambda problem: iter(()))
    reference._MEMO.clear()
    try:
        code = main(["solve", "--controller", "cpid", "--problem", str(_zoo("issue16_ankle")), "--json"])
    finally:
        reference._MEMO.clear()
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["status"] == "infeasible"
    assert "natural frequency 12.3 Hz" in out["message"] and "target.bandwidth_hz = 20" in out["message"]
    with pytest.raises(PhysicalLimitError, match="no cascaded PID"):
        reference._cpid_reference(st.get_controller("cpid"), replace(st.load_problem(_zoo("issue16_ankle"))), 20.0)


def test_an_empty_front_exits_1_with_the_reason(monkeypatch, capsys):
    """`pareto` with no points printed "0/0 certified" and exited 0; now it exits 1 and says why."""
    from sea_tune.cli.main import main
    from sea_tune.fronts import run as front_run
    from sea_tune.fronts.result import Curve, Front, FrontPoint
    from sea_tune.status import Status

    anchor = FrontPoint("pd-dob", None, None, Status.INFEASIBLE, math.nan, {}, {}, None, role="anchor:loud",
                        message="infeasible: resonance peak <= 0.484 dB (the closest design peaks at 0.97 dB)")
    empty = Front("noise_rms", "impedance_db", (Curve("pd-dob", (), (anchor,)),), "ankle", "implementation")
    monkeypatch.setattr(front_run, "run_plan", lambda plan, ex, progress: empty)
    code = main(["pareto", "--controller", "pd-dob", "--problem", str(_zoo("issue16_ankle")), "--points", "2"])
    cap = capsys.readouterr()
    assert code == 1
    assert "0/0 certified" in cap.out and "the loud anchor is infeasible: infeasible: resonance peak" in cap.out
    assert "empty front" in cap.err and "0.97 dB" in cap.err
    assert Curve("pd-dob", ()).why_empty.startswith("no points: the anchors and the reference design leave no range")


def _robust_scenarios(prob):
    from sea_tune.tuning.scenarios import scenarios_of
    from sea_tune.tuning.spec import spec_from_problem

    return scenarios_of(prob, spec_from_problem(prob))


def test_scenario_words_name_the_scenarios_as_the_tuner_does():
    """The reference's failure words name a scenario from its problem alone: the same names as the tuner's."""
    from sea_tune.design.reference import scenario_words

    prob = st.load_problem(_zoo("kong_compact_rotary"))
    scen = _robust_scenarios(prob)
    assert len(scen) == 18 and [scenario_words(prob, sc.problem) for sc in scen] == [sc.name for sc in scen]


def test_derived_cpid_backs_off_its_inner_loop_until_every_scenario_passes():
    """finger_haptic (1e-3 kg m^2, 5 N m/rad, 5.6 Hz at 1 kHz): the slowest rule's inner PI (K_Pi = 8 j_m w_n) is
    unstable at delay 2 with -10 % inertia; 2^(-1/8) of it is stable with the margin and passive in all 18."""
    from sea_tune.design.reference import (
        BACKOFF_STEP,
        STABILITY_DELTA,
        _retargeted,
        cpid_rules,
        reference_design,
        scenario_shortfall,
    )

    prob = st.load_problem(_zoo("finger_haptic"))
    cpid, scen = st.get_controller("cpid"), [sc.problem for sc in _robust_scenarios(prob)]
    gains, src = reference_design(cpid, prob, None, scen[1:])
    kpi0 = 8 * prob.plant.inertia * prob.plant.omega_n
    assert "slowed for robustness" in src and "2^(-1/8)" in src and "bandwidth is 5.6 Hz" in src
    assert gains.KPi == pytest.approx(kpi0 / BACKOFF_STEP) and gains.KIi == pytest.approx(0.5 * gains.KPi)
    assert scenario_shortfall(cpid, prob, scen, gains, STABILITY_DELTA) == ""
    assert st.closed_loop(cpid, prob, gains).bandwidth_hz() == pytest.approx(5.6, rel=1e-4)
    # the rule's own design, before the back-off, fails: unstable in a delay-2, -10 % inertia corner
    rule, words = next(cpid_rules(prob.ideal()))
    assert "8 x 11.3 Hz" in words and rule.KPi == pytest.approx(kpi0)
    fallback: list = []
    assert _retargeted(cpid, prob, 5.6, scen[1:], STABILITY_DELTA, rule, "rule", fallback) is None
    assert any("is unstable in the scenario delay 2, inertia -10 %" in words for _, _, words in fallback)


def test_a_reference_that_fails_a_scenario_says_which_with_figures(monkeypatch):
    """With no back-off allowed, finger_haptic's reference is the rule's design, and its words name the failing
    scenario with its spectral radius and the range of K_Pi that was tried."""
    from sea_tune.design import reference

    monkeypatch.setattr(reference, "BACKOFF_STEPS", 0)
    reference._MEMO.clear()
    prob = st.load_problem(_zoo("finger_haptic"))
    try:
        _, src = reference.reference_design(st.get_controller("cpid"), prob, None, [sc.problem for sc in _robust_scenarios(prob)[1:]])
    finally:
        reference._MEMO.clear()
    assert "but it is unstable in the scenario delay 2, inertia -10 %, damping -10 %, stiffness -10 % (spectral radius 1.01" in src
    assert "slowed from 0.5657 to 0.5657 N m s/rad, passes every scenario" in src
