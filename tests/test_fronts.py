"""Trade-off fronts: certified, non-dominated, behind them the paper's tunings, and as good as a cold solve.

The 20-point fronts of the ideal model and of the default (implementation)
model are computed once each (module-scoped fixtures, on a pool of two
processes; about 15 s and 130 s) and shared by the tests. The executor tests
use a 4-point ideal front.
"""

from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import pytest

import sea_tune as st
from sea_tune.fronts.executors import SerialExecutor, Task, run_graph
from sea_tune.fronts.run import front
from sea_tune.fronts.spec import FrontSpec
from sea_tune.status import Status
from sea_tune.tuning.spec import TuneSpec

CONTROLLERS = ("cpid", "pd-dob", "fsft-af")
#: the cold re-solve may beat the front by at most this much (dB)
COLD_DB = 0.05


def _problem(model: str):
    p = st.default_problem()
    return p.ideal() if model == "ideal" else p


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        yield ex


@pytest.fixture(scope="module")
def fronts(pool):
    """The 20-point noise_rms / impedance_db fronts of the three controllers on the ideal model."""
    return "ideal", front(_problem("ideal"), CONTROLLERS, "noise_rms", "impedance_db", 20, executor=pool)


def _nominal(p):
    """``p`` with ``tune.robustness = 0``: the nominal design (the problem's delay and one more sample)."""
    return replace(p, extra={**p.extra, "tune": {**p.extra.get("tune", {}), "robustness": 0.0}})


@pytest.fixture(scope="module")
def implementation_fronts(pool):
    """The 20-point noise_rms / impedance_db fronts of the three controllers on the default (implementation) model,
    nominal (``tune.robustness = 0``: the fronts' mechanics at 20 points; the robust default's front is
    test_a_robust_front_is_certified_in_every_scenario's, at 4)."""
    return front(_nominal(_problem("implementation")), CONTROLLERS, "noise_rms", "impedance_db", 20, executor=pool)


def test_a_robust_front_is_certified_in_every_scenario(pool):
    """The default (robust) spec: every point of a 4-point cascaded-PID front certified in all 18 scenarios."""
    fr = front(_problem("implementation"), ["cpid"], "noise_rms", "impedance_db", 4, executor=pool)
    curve = fr["cpid"]
    assert len(curve.points) == 4
    for p in curve.points:
        assert p.status == Status.OPTIMAL and p.certified, p.message
        assert len(p.result.scenarios) == 18 and all(s["stable"] and s["passive"] for s in p.result.scenarios)
        assert p.result.robustness is not None and p.x <= p.epsilon and not p.dominated


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_implementation_model_fronts_are_certified_and_nondominated(implementation_fronts, controller):
    """The issue's fronts on the default problem: 20 points, each certified on the sampled loop (proved passive on its
    band in every scenario), within its RMS bound and dominated by no other point."""
    curve = implementation_fronts[controller]
    assert implementation_fronts.model == "implementation" and len(curve.points) == 20
    for p in curve.points:
        assert p.status == Status.OPTIMAL and p.certified and p.passive, (controller, p.epsilon, p.message)
        assert p.result.certificate.band_hz[1] > 0 and not p.dominated
        assert p.bound == {"noise_rms_max": p.epsilon} and p.x <= p.epsilon
    assert len(curve.nondominated()) == 20


@pytest.mark.parametrize("controller", ["pd-dob", "fsft-af"])
def test_implementation_model_paper_tunings_are_outside_the_fronts_spec(implementation_fronts, controller):
    """On the sampled loop the paper's analytic add-on tunings are not designs the front could contain: far off the
    30 Hz bandwidth and not passive with one more sample of delay (the tuner's default scenario). So they may lie
    ahead of the front; the tuner's reference (the rule retargeted on the sampled loop) is its loud end instead."""
    from sea_tune.design.rules import analytic_gains, closed_loop
    from sea_tune.model.controllers import get_controller

    prob = _nominal(_problem("implementation"))
    curve = implementation_fronts[controller]
    analytic = next(r for r in curve.references if "analytic" in r.label)
    assert analytic.metrics["bandwidth_hz"] > 1.5 * prob.target.bandwidth_hz
    ctrl = get_controller(controller)
    late = replace(prob, implementation=prob.implementation.with_delay(prob.implementation.delay_samples + 1))
    assert not closed_loop(ctrl, late, analytic_gains(ctrl, prob)).passivity().passive
    ref = next(r for r in curve.references if "reference" in r.label)
    end = max((p for p in curve.points), key=lambda p: p.x)
    assert end.x == pytest.approx(ref.metrics["noise_rms"], rel=1e-5) and end.y == pytest.approx(ref.metrics["impedance_db"], abs=1e-4)


def test_implementation_model_front(pool):
    """On the default problem's implementation model: certified, non-dominated, the paper's pd-dob behind it.

    The nominal design (``tune.robustness = 0``); the robust default's front (every point certified in the 18
    scenarios) is the acceptance tier's test_implementation_model_fronts_are_certified_and_nondominated.
    """
    p = _problem("implementation")
    nominal = replace(p, extra={**p.extra, "tune": {**p.extra.get("tune", {}), "robustness": 0.0}})
    fr = front(nominal, ["pd-dob"], points=2, executor=pool, front_spec=FrontSpec(chains=1, repair_rounds=0))
    assert fr.model == "implementation"
    curve = fr["pd-dob"]
    assert all(p.certified and not p.dominated for p in curve.points), [p.message for p in curve.points]
    assert all(p.result.implementation is not None and p.result.certificate.band_hz[1] > 0 for p in curve.points)
    assert curve.points[0].x < curve.points[1].x and curve.points[0].y > curve.points[1].y  # quieter costs impedance
    # the tuner's reference (the paper's rule retargeted to 30 Hz on the sampled loop, alpha passive in every
    # scenario) is the loud end of the front, to the tuner's accuracy (its alpha backs off the exact limit)
    ref = next(r for r in curve.references if "reference" in r.label)
    end = curve.points[-1]
    assert end.x == pytest.approx(ref.metrics["noise_rms"], rel=1e-6) and end.y == pytest.approx(ref.metrics["impedance_db"], abs=1e-4)
    # the paper's analytic tuning itself lies ahead of the front, and outside its spec: on the sampled loop
    # its bandwidth is not the 30 Hz target (58 Hz), so it is not a design the front could contain
    analytic = next(r for r in curve.references if "analytic" in r.label)
    assert analytic.metrics["bandwidth_hz"] > 1.5 * 30.0


def _assert_certified_and_nondominated(curve, n: int) -> None:
    """Every point of ``curve`` certified, within its RMS bound, its figures the result's own, and none dominated."""
    assert len(curve.points) == n
    for p in curve.points:
        assert p.status == Status.OPTIMAL, (curve.controller, p.epsilon, p.message)
        assert p.certified and p.passive and p.result.certificate.passive
        assert not p.dominated, (curve.controller, p.epsilon, p.x, p.y)
        assert math.isfinite(p.x) and math.isfinite(p.y)
        # the front's metrics are the result's own figures
        assert p.y == pytest.approx(p.result.objective_parts["impedance_db"], abs=0)
        assert p.x == pytest.approx(math.sqrt(sum(v * v for v in p.result.report.noise_rms.values())), rel=1e-12)
        # a true epsilon-constraint: the point's measured total RMS is within the bound it was tuned for
        assert p.bound == {"noise_rms_max": p.epsilon} and p.result.spec["noise_rms_max"] == p.epsilon
        assert p.x <= p.epsilon, (curve.controller, p.x, p.epsilon)
    # independently of the stored flags: no point is beaten in one metric and matched in the other by another,
    # beyond what each figure is accurate to (the objective to 1e-6 dB, the noise RMS to 1e-9 relative)
    tx = lambda v: 1e-9 * abs(v)  # noqa: E731
    ty = lambda v: max(1e-6 * abs(v), 1e-6)  # noqa: E731
    pts = [(p.x, p.y) for p in curve.points]
    for i, (a, b) in enumerate(pts):
        for j, (c, d) in enumerate(pts):
            if j != i:
                assert not (c <= a + tx(a) and d <= b + ty(b) and (c < a - tx(a) or d < b - ty(b))), (curve.controller, i, j)
    assert len(curve.nondominated()) == n


def _assert_paper_tuning_on_or_behind(curve) -> None:
    """The paper's analytic tuning is dominated by, or equal to, a point of the front (1e-6 relative, 1e-6 dB)."""
    analytic = next(r for r in curve.references if "analytic" in r.label)
    ax, ay = analytic.metrics["noise_rms"], analytic.metrics["impedance_db"]
    assert any(p.x <= ax * (1 + 1e-6) and p.y <= ay + 1e-6 for p in curve.nondominated()), (curve.controller, ax, ay)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_points_are_certified_and_nondominated(fronts, controller):
    _assert_certified_and_nondominated(fronts[1][controller], 20)


@pytest.mark.parametrize("controller", ["pd-dob", "fsft-af"])
def test_paper_tunings_lie_on_or_behind_the_front(fronts, controller):
    _assert_paper_tuning_on_or_behind(fronts[1][controller])


def test_small_fronts_are_certified_and_nondominated():
    """The fast tier's sibling of the 20-point front tests: 4-point ideal fronts of the add-ons, every point
    certified and non-dominated, and the paper's tunings on or behind them."""
    fr = _small(None)
    for c in ("pd-dob", "fsft-af"):
        _assert_certified_and_nondominated(fr[c], 4)
        _assert_paper_tuning_on_or_behind(fr[c])


def _heads(n: int, chains: int) -> set[int]:
    """The loosest point of each chain (solved cold as well as warm): excluded from the cold check."""
    import numpy as np

    return {int(b[-1]) for b in np.array_split(np.arange(n), chains)}


@pytest.mark.parametrize("which", ["fronts", "implementation_fronts"])
def test_three_points_of_each_front_match_a_cold_solve(which, request, pool):
    """At three points that no chain head solved cold, a cold solve of the same spec is not better by 0.05 dB
    (on the ideal and on the implementation model)."""
    got = request.getfixturevalue(which)
    model, fr = got if isinstance(got, tuple) else (got.model, got)
    heads = _heads(20, FrontSpec().chains)
    picks = [k for k in (2, 7, 16) if k not in heads]
    assert len(picks) == 3
    jobs = {}
    for c in CONTROLLERS:
        for k in picks:
            p = fr[c].points[k]
            jobs[(c, k)] = pool.submit(st.solve, _problem(model), c, TuneSpec.from_table(p.result.spec))  # the point's own spec
    compared = []
    for (c, k), fut in jobs.items():
        cold = fut.result()
        y = fr[c].points[k].y
        if cold.status == Status.OPTIMAL:  # a cold solve that fails to certify has no figure to compare
            assert cold.objective_parts["impedance_db"] >= y - COLD_DB, (model, c, k, cold.objective, y)
            compared.append((c, k))
    print("cold re-solves certified:", compared)
    assert len(compared) >= 7, compared


# ------------------------------------------------------------------ executors


def _small(executor):
    return front(_problem("ideal"), ["pd-dob", "fsft-af"], points=4, executor=executor)


def test_executors_agree_bit_for_bit(tmp_path):
    """Serial, a process pool and a Dask LocalCluster on 127.0.0.1 give the same front, but for wall times.

    Bit for bit because every worker is this machine, with its libraries: each task is the same arithmetic on
    the same inputs. Across machines it need not be (see the README), and no test compares that bit for bit.
    """
    distributed = pytest.importorskip("distributed")
    serial = _small(None).to_dict(wall_times=False)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        pooled = _small(ex).to_dict(wall_times=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dasked = _small(client.get_executor(pure=False)).to_dict(wall_times=False)
    assert pooled == serial
    assert dasked == serial
    assert all(p["status"] == "optimal" for c in serial["fronts"] for p in c["points"])
    # and the JSON round trip keeps every figure
    fr = _small(None)
    path = fr.write(tmp_path / "f.json")
    back = st.Front.from_dict(__import__("json").loads(path.read_text()))
    assert back.to_dict() == fr.to_dict()


def test_a_crash_inside_one_point_is_that_points_solver_error(monkeypatch):
    import sea_tune.tuning.solve as tuning_solve

    real = tuning_solve.solve

    def flaky(problem, controller, spec=None, **kw):
        if spec is not None and spec.seed == 2 and spec.noise_weight == 0:  # the third point (seeds vary by index)
            raise RuntimeError("boom")
        return real(problem, controller, spec, **kw)

    monkeypatch.setattr(tuning_solve, "solve", flaky)
    fr = front(_problem("ideal"), "pd-dob", points=4, executor=SerialExecutor(), front_spec=FrontSpec(repair_rounds=0))
    st_ = [p.status for p in fr["pd-dob"].points]
    assert st_[2] == Status.SOLVER_ERROR and "RuntimeError: boom" in fr["pd-dob"].points[2].message
    assert [s for i, s in enumerate(st_) if i != 2] == [Status.OPTIMAL] * 3


def test_run_graph_builds_inputs_from_results_and_survives_a_failure():
    tasks = [Task("a", _double, lambda d: 2), Task("b", _double, lambda d: d["a"] + 1, ("a",)),
             Task("c", _boom, lambda d: 0), Task("d", _double, lambda d: d["c"], ("c",))]
    out = run_graph(SerialExecutor(), tasks)
    assert out["a"] == 4 and out["b"] == 10
    assert "ZeroDivisionError" in out["c"]["crashed"]
    assert out["d"] == out["c"]  # its input was the failure record, which it returned as it is


def test_task_key_is_frozen_hashable_and_names_itself():
    import dataclasses

    from sea_tune.fronts.tasks import TaskKey

    k = TaskKey.point("pd-dob", 3)
    assert hash(k) == hash(TaskKey.point("pd-dob", 3)) and {k: 1}[TaskKey("pd-dob", "point", "", 3)] == 1
    assert k != TaskKey.point("pd-dob", 3, cold=True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.index = 4  # type: ignore[misc]
    assert [str(x) for x in (k, TaskKey.point("pd", 0, cold=True), TaskKey.anchor("cpid", "loud", 1),
                             TaskKey.reference("pd", "analytic"))] == ["pd-dob/p3", "pd/p0/cold", "cpid/loud#1", "pd/ref:analytic"]
    with pytest.raises(ValueError, match="task kind"):
        TaskKey("pd", "chain")


def test_task_outcomes_round_trip_through_plain_data():
    import pickle

    from sea_tune.fronts.tasks import DesignOutcome, PointOutcome

    res = {"name": "pd", "status": "optimal", "objective": -3.5, "gains": {"kp": 1.0}, "solver": {"cuts_hz": {"s": [1.0]}}}
    ok = PointOutcome(res, {"impedance_db": -3.5, "noise_rms": 0.2})
    for out in (ok, PointOutcome(user_error="no such bandwidth"), PointOutcome(crashed="RuntimeError: boom")):
        d = pickle.loads(pickle.dumps(out.to_dict()))  # what crosses a process pool
        assert PointOutcome.from_dict(d) == out and PointOutcome.from_dict(d).to_dict() == out.to_dict()
    assert ok.certified and ok.objective == -3.5 and ok.gains == {"kp": 1.0} and ok.cuts_hz == {"s": [1.0]}
    assert ok.rank == (False, -3.5) and PointOutcome(crashed="x").rank == (True, 0.0)
    failed = PointOutcome({**res, "status": "infeasible"}, {"impedance_db": -3.5})
    assert not failed.certified and failed.gains is None and failed.metrics_or_none is None
    # a crash record of the executor, or a stray value, reads as a crash
    assert PointOutcome.from_dict({"crashed": "EOFError"}).crashed == "EOFError"
    assert PointOutcome.from_dict(None).crashed == "None"
    design = DesignOutcome({"kp": 1.0}, {"impedance_db": -1.0}, True, True)
    assert DesignOutcome.from_dict(design.to_dict()) == design and design.metrics_or_none == {"impedance_db": -1.0}
    assert not DesignOutcome.from_dict({"user_error": "no"}).ok


def _double(x):
    return 2 * x if not isinstance(x, dict) else x


def _boom(_x):
    return 1 / 0


# --------------------------------------------------------------- the API's rules


def test_hypervolume_is_exact_in_two_dimensions():
    from sea_tune.fronts.result import Curve, Front, FrontPoint

    pts = tuple(FrontPoint("pd", x, y, Status.OPTIMAL, 0.0, {}, {}, None) for x, y in ((1.0, 3.0), (2.0, 1.0), (3.0, 2.5)))
    fr = Front("noise_rms", "impedance_db", (Curve("pd", pts),))
    # the union of the boxes [1,4]x[3,4] and [2,4]x[1,4] (the third point adds nothing): 3 + 6 - 2
    assert fr.hypervolume((4.0, 4.0)) == pytest.approx(7.0)
    assert fr.hypervolume((0.5, 4.0)) == 0.0  # no point is below the reference in both metrics
    assert fr.hypervolume((1.5, 4.0)) == pytest.approx(0.5)
    # a higher-is-better x counts from the reference upwards: [0,3]x[2.5,4] and [0,2]x[1,4], 4.5 + 6 - 3
    bw = Front("bandwidth_hz", "impedance_db", (Curve("pd", pts),))
    assert bw.hypervolume((0.0, 4.0)) == pytest.approx(7.5)


@pytest.mark.parametrize("kw, match", [
    ({"x": "noise_rmss"}, "unknown metric 'noise_rmss'"),
    ({"x": "impedance_db", "y": "impedance_db"}, "both 'impedance_db'"),
    ({"points": 1}, "points must be a whole number >= 2"),
    ({"x": "noise_rms", "y": "peak_db"}, "one of x and y must be impedance_db"),
    ({"x": "noise_asd_peak:output_acceleration"}, "does not use the output_acceleration sensor"),
    ({"x": "delay_margin_ms"}, "implementation model only"),
    ({"controllers": ["pd", "pd"]}, "listed twice"),
    ({"controllers": ["pid"]}, "unknown controller"),
])
def test_bad_input_raises_before_anything_runs(kw, match):
    class Refuse(SerialExecutor):
        def submit(self, *a, **k):
            raise AssertionError("dispatched")

    args = {"problem": _problem("ideal"), "controllers": ["pd"], **kw}
    with pytest.raises(st.SeaTuneError, match=match):
        front(executor=Refuse(), **args)


# ------------------------------------------------------------------- the CLI


def _cli(*args, cwd, timeout=600):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "sea_tune.cli", "pareto", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("args, words", [
    (["--x", "noise_rmss"], "unknown metric 'noise_rmss'"),
    (["--x", "impedance_db", "--y", "impedance_db"], "both 'impedance_db'"),
    (["--points", "1"], "--points = 1 is outside the supported number of points per front"),
    (["--plot", "nofolder/front.png"], "--plot: folder"),
    (["--plot", "front.pdf"], "must end in .png or .svg"),
    (["--workers", "0"], "--workers = 0 is outside the supported number of worker processes"),
])
def test_cli_bad_input_exits_2_with_one_line_and_no_file(tmp_path, args, words):
    r = _cli("--controller", "pd", "--ideal", "--out", "front.json", *args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and words in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []  # no partial output
    r = _cli("--controller", "pd", "--ideal", "--json", *args, cwd=tmp_path)
    doc = __import__("json").loads(r.stdout)
    assert r.returncode == 2 and doc["status"] == "error" and words in doc["message"]


def _dead_port() -> int:
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))  # a port nothing listens on
    port = s.getsockname()[1]
    s.close()
    return port


def test_unreachable_scheduler_is_a_user_error_within_10_s():
    import time

    pytest.importorskip("distributed")
    from sea_tune.fronts.executors import make_executor

    port = _dead_port()
    t0 = time.monotonic()
    with pytest.raises(st.SeaTuneError, match="cannot reach a Dask scheduler at tcp://127.0.0.1"):
        with make_executor(scheduler=f"tcp://127.0.0.1:{port}"):
            pass
    assert time.monotonic() - t0 < 10.0 + 2.0


def test_cli_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path):
    pytest.importorskip("distributed")
    port = _dead_port()
    r = _cli("--controller", "pd", "--ideal", "--scheduler", f"tcp://127.0.0.1:{port}", "--out", "f.json", cwd=tmp_path)
    assert r.returncode == 2 and "cannot reach a Dask scheduler" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_draws_writes_and_prints_the_front(tmp_path):
    r = _cli("--controller", "pd-dob", "--controller", "fsft-af", "--ideal", "--points", "3", "--json",
             "--out", "f.json", "--plot", "f.svg", "--workers", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads(r.stdout)
    assert json.loads((tmp_path / "f.json").read_text()) == doc
    assert [f["controller"] for f in doc["fronts"]] == ["pd-dob", "fsft-af"]
    for f in doc["fronts"]:
        assert f["x"] == "noise_rms" and f["y"] == "impedance_db" and len(f["points"]) == 3
        for p in f["points"]:
            assert {"x", "y", "gains", "passive", "status"} <= set(p) and p["status"] == "optimal" and p["passive"]
    svg = (tmp_path / "f.svg").read_text()
    assert "<svg" in svg and "total noise torque RMS (N m)" in svg and "analytic" in svg
    assert r.stderr == ""  # no progress bar when stderr is not a terminal
