"""Problem files and parameter validation: every bad input names its field and the fix."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

import sea_tune as st
from sea_tune.model.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[1]


def base_doc() -> dict:
    return tomllib.loads((ROOT / "problems" / "symbitron.toml").read_text())


def test_default_problem_matches_table2():
    p = st.default_problem()
    assert (p.plant.inertia, p.plant.damping, p.plant.stiffness) == (0.9581, 1.9162, 1535.0)
    assert (p.sensors.torque, p.sensors.motor_velocity, p.sensors.output_acceleration) == (0.0262, 0.0018, 0.2107)
    assert (p.target.bandwidth_hz, p.target.damping_ratio, p.target.damping_ratio_pd) == (30.0, 0.7, 1.0)
    assert (p.dob.filter_hz, p.af.filter_hz) == (10.0, 20.0)
    assert p.dob.alpha is None and p.af.alpha is None
    assert p.cpid == st.CPIDGains(KPo=1.0, KIo=0.5, KDo=0.015, KPi=6.0, KIi=3.0)
    assert p.name == "symbitron"


@pytest.mark.parametrize(
    ("table", "key", "value", "match"),
    [
        ("plant", "inertia", -1.0, r"plant\.inertia must be positive"),
        ("plant", "damping", 0.0, r"plant\.damping must be positive"),
        ("plant", "stiffness", math.inf, r"plant\.stiffness must be finite"),
        ("plant", "stiffness", math.nan, r"plant\.stiffness must be finite"),
        ("plant", "inertia", "heavy", r"plant\.inertia must be a number, got str"),
        ("plant", "inertia", True, r"plant\.inertia must be a number, got bool"),
        ("sensors", "torque", -0.1, r"sensors\.torque must be positive"),
        ("target", "bandwidth_hz", 0, r"target\.bandwidth_hz must be positive"),
        ("target", "damping_ratio", [0.7], r"target\.damping_ratio must be a number, got list"),
        ("dob", "alpha", 1.5, r"dob\.alpha must be at most 1"),
        ("af", "alpha", -0.1, r"af\.alpha must be non-negative"),
        ("af", "filter_hz", 0.0, r"af\.filter_hz must be positive"),
        ("cpid", "KIi", 0.0, r"cpid\.KIi must be positive"),
        ("cpid", "KDo", -1.0, r"cpid\.KDo must be non-negative"),
    ],
)
def test_bad_values_name_the_key(table, key, value, match):
    doc = base_doc()
    doc[table][key] = value
    with pytest.raises(st.ParameterError, match=match):
        problem_from_dict(doc, "test.toml")


def test_unknown_key_lists_the_valid_ones():
    doc = base_doc()
    doc["plant"]["intertia"] = 1.0
    with pytest.raises(st.ProblemFileError, match=r"unknown key\(s\) plant\.intertia; \[plant\] takes inertia, damping, stiffness"):
        problem_from_dict(doc, "test.toml")


def test_unknown_table():
    doc = base_doc()
    doc["controller"] = {}
    with pytest.raises(st.ProblemFileError, match=r"unknown table\(s\) or key\(s\) controller"):
        problem_from_dict(doc, "test.toml")


def test_missing_key_and_table():
    doc = base_doc()
    del doc["plant"]["stiffness"]
    with pytest.raises(st.ProblemFileError, match=r"missing key\(s\) plant\.stiffness"):
        problem_from_dict(doc, "test.toml")
    doc = base_doc()
    del doc["sensors"]
    with pytest.raises(st.ProblemFileError, match=r"missing table\(s\) \[sensors\]"):
        problem_from_dict(doc, "test.toml")


def test_table_of_wrong_type():
    doc = base_doc()
    doc["plant"] = 3.0
    with pytest.raises(st.ProblemFileError, match=r"\[plant\] must be a table"):
        problem_from_dict(doc, "test.toml")


def test_file_errors(tmp_path):
    with pytest.raises(st.ProblemFileError, match="not found"):
        st.load_problem(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant\ninertia = 1")
    with pytest.raises(st.ProblemFileError, match="is not valid TOML"):
        st.load_problem(bad)


def test_optional_tables_default():
    doc = base_doc()
    for t in ("dob", "af", "cpid"):
        del doc[t]
    p = problem_from_dict(doc)
    assert p.cpid is None and p.dob.filter_hz == 10.0 and p.af.filter_hz == 20.0
    res = st.analyze(p)
    assert "cpid" in res.skipped and "[cpid]" in res.skipped["cpid"]
    assert "cpid" not in [r.name for r in res.controllers]
    with pytest.raises(st.ParameterError, match=r"cannot analyse cpid: .*\[cpid\]"):
        st.analyze(p, ["cpid"])


def test_analysis_bands_validated():
    doc = base_doc()
    doc["analysis"] = {"impedance_band_hz": [10.0, 1.0]}
    with pytest.raises(st.ParameterError, match=r"analysis\.impedance_band_hz must have low < high"):
        problem_from_dict(doc)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: st.Plant(1.0, -2.0, 3.0), r"plant\.damping must be positive"),
        (lambda: st.Sensors(0.1, 0.1, float("nan")), r"sensors\.output_acceleration must be finite"),
        (lambda: st.Target(30.0, damping_ratio=-0.7), r"target\.damping_ratio must be positive"),
        (lambda: st.TorqueFeedbackGains(KP=float("inf"), KD=0.1), r"gains\.KP must be finite"),
        (lambda: st.CPIDGains(1, 0.5, 0.015, 6, -3), r"gains\.KIi must be positive"),
        (lambda: st.AddonGains(st.TorqueFeedbackGains(1, 0.1), alpha=2.0, filter_hz=10), r"alpha must be at most 1"),
        (lambda: st.get_controller("pd").gains_from_dict({"KP": 1, "KD": 0.1, "KI": 3}), r"unknown gain\(s\) \['KI'\] for pd; valid gains are \['KP', 'KD'\]"),
        (lambda: st.get_controller("pd-dob").gains_from_dict({"KP": 1, "KD": 0.1}), r"need \['alpha', 'filter_hz'\]"),
    ],
)
def test_api_validation(build, match):
    with pytest.raises(st.SeaTuneError, match=match):
        build()


@pytest.mark.parametrize("name", ["lqr", "pd-dob-dob", "pd-xyz", "", "dob"])
def test_unknown_controller_lists_valid_names(name):
    with pytest.raises(st.UnknownControllerError, match=r"valid names are fsft, fsfm, cpid, pd, mrac, pd-dob"):
        st.get_controller(name)


def test_compositions_beyond_the_paper():
    for name in ("cpid-dob", "mrac-af", "fsfm-dob", "pd-af-dob"):
        rep = st.summarize(st.closed_loop(name, st.default_problem().ideal()), st.default_problem().ideal())
        assert rep.stable and rep.passive and rep.dc_gain == pytest.approx(1.0, abs=1e-12)


def test_unattainable_pd_target_is_a_clear_error():
    p = st.default_problem()
    # a bandwidth so low that the damping correction delta_zeta would be negative
    low = p.with_bandwidth(0.05)
    with pytest.raises(st.UnattainableTargetError, match=r"target\.bandwidth_hz = 0\.05 cannot be met by PD"):
        st.analytic_gains("pd", low)
    res = st.analyze(low)
    assert {"pd", "pd-dob", "pd-af"} <= set(res.skipped)


def test_gains_type_mismatch():
    p = st.default_problem()
    with pytest.raises(st.ParameterError, match="pd takes TorqueFeedbackGains, got CPIDGains"):
        st.closed_loop("pd", p, p.cpid)


@pytest.mark.parametrize("name", ["pd", "cpid", "mrac", "pd-dob", "fsft-af", "pd-af-dob", "cpid-dob-af"])
def test_gains_dict_round_trip(name):
    p = st.default_problem()
    ctrl = st.get_controller(name)
    g = st.closed_loop(ctrl, p).gains
    d = g.as_dict()
    assert ctrl.gains_from_dict(d) == g
    if name.count("-") == 2:
        assert {"alpha", "filter_hz", "inner_alpha", "inner_filter_hz"} <= set(d)
