"""The backend registry and the one cutting-plane loop.

Canonical problems with known answers are run on every backend that applies
(after cvxpy's ``tests/solver_test_helpers.py``): an add-on's alpha has the
exact answer ``alpha_max``, for IPOPT and for Clarabel alike.
"""

from __future__ import annotations

import numpy as np
import pytest

import sea_tune as st
from sea_tune.status import Status
from sea_tune.tuning import spec as spec_mod
from sea_tune.tuning.backends import BACKENDS, METHODS, choose
from sea_tune.tuning.backends.base import BackendResult
from sea_tune.tuning.formulation import resolve
from sea_tune.tuning.loop import run
from sea_tune.tuning.spec import TuneSpec


@pytest.fixture(scope="module")
def prob() -> st.Problem:
    return st.default_problem().ideal()


def test_methods_are_derived_from_the_registry():
    assert METHODS == spec_mod.METHODS == ("auto", "nlp", "convex")
    assert {b.method for b in BACKENDS.values()} == set(METHODS) - {"auto"}


@pytest.mark.parametrize("backend", list(BACKENDS.values()), ids=list(BACKENDS))
def test_status_tables_map_onto_the_one_vocabulary(backend):
    assert backend.STATUS_MAP, backend.name
    assert all(isinstance(v, Status) for v in backend.STATUS_MAP.values())
    assert backend.map_status("no such status") == Status.SOLVER_ERROR
    assert backend.accepts in ("any", "alpha", "outer")


@pytest.mark.parametrize(
    ("name", "method", "chain"),
    [
        ("cpid", "auto", ["ipopt"]),
        ("cpid", "nlp", ["ipopt"]),
        ("cpid", "convex", ["ipopt", "clarabel-cpid-outer"]),
        ("pd-dob", "auto", ["clarabel-alpha"]),
        ("pd-dob", "nlp", ["ipopt"]),
        ("pd-dob", "convex", ["clarabel-alpha"]),
        ("fsft", "auto", ["ipopt"]),
    ],
)
def test_choose(prob, name, method, chain):
    r = resolve(prob, st.get_controller(name), TuneSpec(method=method))
    assert [b.name for b in choose(r)] == chain


def test_choose_rejects_a_family_that_does_not_apply(prob):
    r = resolve(prob, st.get_controller("fsft"), TuneSpec(method="convex"))
    with pytest.raises(st.ParameterError, match=r'tune\.method = "convex" applies to'):
        choose(r)


@pytest.mark.parametrize("backend", ["ipopt", "clarabel-alpha"])
@pytest.mark.parametrize("name", ["pd-dob", "fsft-af"])
def test_canonical_alpha_problem_on_every_backend(prob, backend, name):
    """Maximise alpha subject to passivity: the answer is the exact alpha_max, on each backend."""
    r = resolve(prob, st.get_controller(name), TuneSpec())
    out = run(BACKENDS[backend], r)
    assert out.status == Status.OPTIMAL
    exact = st.analytic_gains(name, prob).alpha
    assert out.values["alpha"] == pytest.approx(exact, abs=1e-3)
    assert out.values["alpha"] <= exact * (1 + 1e-12)
    assert out.info["certified"] >= 1
    assert any(t["status"] == "certified" for t in out.info["trajectories"])


def test_loop_stops_on_a_constraint_the_free_gains_cannot_move(prob):
    r = resolve(prob, st.get_controller("pd-dob"), TuneSpec(method="nlp", resonance_peak_db=0.5))
    out = run(BACKENDS["ipopt"], r)
    assert out.status == Status.INFEASIBLE and not out.solver_failed
    assert "does not depend on the free gains" in out.message


def test_loop_reports_a_solver_failure_as_a_status(prob, monkeypatch):
    """A backend round that fails becomes the loop's status, with the backend's message."""
    r = resolve(prob, st.get_controller("pd"), TuneSpec())

    class Failing:
        info: dict = {}

        def prepare(self, grids):
            pass

        def start(self, grids):
            return BackendResult(Status.ITERATION_LIMIT, message="ran out")

        round = refine = None  # never reached: the first round already failed

    monkeypatch.setattr(BACKENDS["ipopt"], "session", lambda r, start=None, **kw: Failing())
    out = run(BACKENDS["ipopt"], r)
    assert out.status == Status.ITERATION_LIMIT and out.message == "ran out" and out.solver_failed


def test_status_is_a_string_enum():
    assert Status.OPTIMAL == "optimal" and f"{Status.NOT_CERTIFIED}" == "not_certified"
    assert st.STATUSES == ("optimal", "infeasible", "iteration_limit", "solver_error", "not_certified")


def test_halton_starts_are_scipys_unscrambled_halton():
    from scipy.stats import qmc

    from sea_tune.tuning.starts import halton

    for d in (1, 2, 5, 9):
        assert np.array_equal(halton(6, d), qmc.Halton(d, scramble=False).random(7)[1:])
