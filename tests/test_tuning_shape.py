"""The tuning layer's shape: a frozen resolved problem, typed constraint kinds, a caller-owned NLP cache, and
one place that tells the two models apart."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

import sea_tune as st
from sea_tune.model.controllers import get_controller
from sea_tune.tuning.backends import BACKENDS
from sea_tune.tuning.backends.ipopt import IpoptSettings, NLPCache
from sea_tune.tuning.backends.ipopt.nlp import ROW_BUILDERS
from sea_tune.tuning.constraints import ConstraintKind
from sea_tune.tuning.formulation import RunOptions, resolve
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec

TUNING = Path(__file__).resolve().parents[1] / "sea_tune" / "tuning"
#: every requirement at once, so that every constraint builder runs
EVERYTHING = TuneSpec(bandwidth_hz=5.0, noise_rms_max=0.05, passivity_margin=0.01, tracking_error_max="reference", impedance_excess_db=1.0)


@pytest.fixture(scope="module")
def ideal():
    return st.default_problem().ideal()


@pytest.mark.parametrize("model", ["ideal", "implementation"])
def test_resolved_is_frozen_and_every_constraint_has_a_kind(model):
    prob = st.default_problem()
    prob = prob.ideal() if model == "ideal" else prob
    # the step targets, on either model (the ideal loop's exact discretisation, see test_step_tuning.py)
    step = {"overshoot_pct": 20.0, "settling_time_ms": 400.0, "rise_time_ms": 70.0}  # all met by the reference: its noise budgets stay
    r = resolve(prob, get_controller("pd"), dataclasses.replace(EVERYTHING, **step))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.free = ["KP"]  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        RunOptions().start_part = (0, 2)  # type: ignore[misc]
    kinds = [c.kind for c in r.constraints]
    assert all(isinstance(k, ConstraintKind) for k in kinds)
    assert set(kinds) == set(ConstraintKind)  # the spec poses every kind once (a noise budget per sensor)
    for c in r.constraints:  # the names in the JSON output are the kinds' values
        assert c.name == (f"noise:{c.sensor}" if c.kind is ConstraintKind.NOISE else c.kind.value)
    assert set(ROW_BUILDERS) == set(ConstraintKind)


def test_a_fresh_nlp_cache_builds_once_for_two_solves_and_answers_as_the_default(ideal):
    cache = NLPCache()
    spec = TuneSpec(resonance_peak_db=3.0)
    a = solve(ideal, "pd", spec, nlp_cache=cache)
    assert cache.builds == 1 and len(cache) == 1
    b = solve(ideal, "pd", TuneSpec(resonance_peak_db=2.5), nlp_cache=cache)  # another bound: the same NLP, rebound
    assert cache.builds == 1 and len(cache) == 1
    default = solve(ideal, "pd", spec)  # the thread's own cache
    assert a.status == default.status == "optimal" and b.status == "optimal"
    assert a.gains.as_dict() == default.gains.as_dict() and a.objective == default.objective
    assert a.checks == default.checks and a.message == default.message


def test_ipopt_settings_are_frozen_and_default_to_the_tested_options():
    s = IpoptSettings()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.tol = 1e-3  # type: ignore[misc]
    assert s.options(cheap_hessian=False) == {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-9,
        "ipopt.acceptable_tol": 1e-7, "ipopt.max_iter": 500, "ipopt.mu_strategy": "adaptive",
    }
    assert s.options(cheap_hessian=True)["ipopt.hessian_approximation"] == "limited-memory"


def test_convex_backends_declare_the_ideal_model_only():
    assert {n: sorted(b.models) for n, b in BACKENDS.items()} == {
        "ipopt": ["ideal", "implementation"], "clarabel-alpha": ["ideal"], "clarabel-cpid-outer": ["ideal"],
    }


def test_the_tuning_layer_asks_the_model_in_two_places():
    """``by_model`` (the NLP's terms and the verification) and the registry's capability check; each commented."""
    hits = []
    for p in sorted(TUNING.rglob("*.py")):
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if re.search(r"\bmodel\s*(==|!=)|\.model\s+in\b|isinstance\([^)]*SampledLoop", line):
                hits.append(f"{p.relative_to(TUNING)}:{i}")
    assert len(hits) == 2, hits
