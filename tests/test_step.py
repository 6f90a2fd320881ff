"""Step responses and their figures (issue 18, item 1): both models, checked against independent simulations."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sim_linear
from scipy.linalg import expm as scipy_expm

from sea_tune.analysis.step import StepInfo, check_settling_band, expm
from sea_tune.cli.main import main
from sea_tune.design.analyze import analyze
from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.exact.poly import pmul, pscale
from sea_tune.exact.rational import Q
from sea_tune.model.controllers import PAPER_CONTROLLERS
from sea_tune.model.problem import load_problem
from sea_tune.model.zoh import zoh_plant

FIELDS = ("overshoot_pct", "rise_time_ms", "settling_time_ms", "peak_time_ms", "steady_state_error", "undershoot_pct")


@pytest.fixture(scope="module")
def problem():
    return load_problem(None)


@pytest.fixture(scope="module")
def analysis(problem):
    return analyze(problem).to_dict()


def test_expm_agrees_with_scipy():
    rng = np.random.default_rng(1)
    for scale in (1e-3, 1.0, 5.0, 3e3):
        a = (rng.normal(size=(6, 6)) - (4.0 * np.eye(6) if scale > 10 else 0.0)) * scale  # large: a stable one
        assert np.allclose(expm(a), scipy_expm(a), rtol=1e-12, atol=1e-13 * np.abs(scipy_expm(a)).max())


def test_expm_of_a_stack_is_each_matrix_expm_with_its_own_scaling():
    """The batched exponential (a step response's 600 times at once) is the per-matrix one, norms 0 to 3e3 mixed."""
    rng = np.random.default_rng(2)
    base = rng.normal(size=(6, 6)) - 4.0 * np.eye(6)
    scales = np.array([0.0, 1e-3, 0.3, 1.0, 5.0, 40.0, 3e3, 0.7, 2e2])  # squarings from 0 to about 14, out of order
    stack = base[None] * scales[:, None, None]
    got = expm(stack)
    assert got.shape == stack.shape
    for a, e in zip(stack, got):
        np.testing.assert_allclose(e, expm(a), rtol=1e-14, atol=1e-15 * np.abs(expm(a)).max())
        np.testing.assert_allclose(e, scipy_expm(a), rtol=1e-12, atol=1e-13 * np.abs(scipy_expm(a)).max())
    assert expm(np.zeros((0, 3, 3))).shape == (0, 3, 3)


def test_analyze_json_has_the_step_figures_of_all_nine(analysis):
    rows = {r["name"]: r for r in analysis["controllers"]}
    assert set(rows) == set(PAPER_CONTROLLERS)
    for name, r in rows.items():
        st = r["step"]
        for k in FIELDS:
            assert isinstance(st[k], float) and math.isfinite(st[k]), (name, k)
        assert st["settling_band"] == 0.02
        assert st["overshoot_pct"] >= 0 and st["rise_time_ms"] > 0 and st["peak_time_ms"] > 0
        assert st["steady_state_value"] == pytest.approx(r["dc_gain"], rel=1e-12)


def test_cpid_has_a_steady_state_error_from_its_leaky_integrators(analysis):
    rows = {r["name"]: r["step"] for r in analysis["controllers"]}
    assert rows["cpid"]["steady_state_error"] > 0.01  # the leak leaves the cascade's DC gain below 1
    assert abs(rows["pd"]["steady_state_error"]) < 1e-12  # no integrator: unit DC gain


def _peak_estimate_pct(peak_db: float) -> float:
    """Overshoot of the second-order loop with resonance peak ``peak_db``: Mr = 1/(2 z sqrt(1 - z^2))."""
    mr = 10 ** (peak_db / 20)
    if mr <= 1.0:
        return 100 * math.exp(-math.pi / math.sqrt(1.0))  # z >= 1/sqrt(2): at most the z = 1/sqrt(2) value
    zeta = math.sqrt((1 - math.sqrt(1 - 1 / mr**2)) / 2)
    return 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))


def test_overshoot_is_not_the_resonance_peak(analysis):
    """Same peak within 0.5 dB, overshoots 2x apart; else the largest mismatch with the peak-based estimate.

    On the default problem no pair qualifies (the README reports the mismatch): MRAC's 5.69 dB peak
    predicts about 42 % overshoot from the second-order formula, and its step overshoots 11.6 %.
    """
    rows = [(r["name"], r["resonance_peak_db"], r["step"]["overshoot_pct"]) for r in analysis["controllers"]]
    pairs = [(a, b) for a in rows for b in rows if a[0] < b[0] and abs(a[1] - b[1]) <= 0.5
             and max(a[2], b[2]) >= 2 * min(a[2], b[2])]
    if pairs:
        return
    ratios = {n: _peak_estimate_pct(p) / os for n, p, os in rows}
    worst = max(ratios, key=lambda n: abs(math.log(ratios[n])))
    assert worst == "mrac"
    assert ratios[worst] > 3.0  # the peak-based estimate is off by a factor of more than 3


@pytest.mark.parametrize("name", ["fsft", "cpid", "pd-dob", "mrac"])
def test_samples_match_an_exact_recursion_and_dlsim(problem, name):
    """The step at the samples against the exact rational recursion of ``k Nd c_d / char`` and scipy's dlsim.

    dlsim runs that fraction's coefficients in z rounded to floats: where the poles cluster near z = 1
    (cpid's leaky integrators, the DOB's filter) that rounding alone moves its response by 1e-8 to 1e-5, so against dlsim
    the step must agree to 1e-9 beyond dlsim's own distance from the exact recursion.
    """
    from scipy.signal import dlsim

    loop = closed_loop(name, problem)
    ex = loop._exact_law
    _, nd, _ = zoh_plant(loop.plant, ex.period_s, exact=True)
    num = pscale(pmul(nd, ex.nums["d"]), Q(loop.plant.stiffness))
    char = loop.characteristic()
    n, deg = 250, len(char) - 1
    ys: list = []
    for k in range(n):  # sum_i char_i y_{k-deg+i} = sum_i num_i u_{k-deg+i}, u = 1 from k = 0
        acc = sum((c for i, c in enumerate(num) if k - deg + i >= 0), Q(0))
        acc -= sum((c * ys[k - deg + i] for i, c in enumerate(char[:-1]) if k - deg + i >= 0), Q(0))
        ys.append(acc / char[-1])
    exact = np.array([float(y) for y in ys])
    got = loop.step(np.arange(n) * float(ex.period_s)).torque
    assert np.max(np.abs(got - exact)) <= 1e-9 * np.max(np.abs(exact))
    numf = [float(c) for c in num][::-1]
    denf = [float(c) for c in char][::-1]
    _, y = dlsim((numf, denf, float(ex.period_s)), np.ones(n))
    own = np.max(np.abs(y.ravel() - exact))
    assert np.max(np.abs(got - y.ravel())) <= own + 1e-9 * np.max(np.abs(exact))


@pytest.mark.parametrize("name", ["fsft", "pd", "cpid"])
def test_inter_sample_maximum_against_a_100x_finer_simulation(problem, name):
    """The figure's peak is at least the fine simulation's, and above it by at most 1e-6 relative."""
    loop = closed_loop(name, problem)
    info = loop.step_info()
    steps = int(info.peak_time_ms) + 20
    sub = 16 * 100  # the figures' sub-grid is 16 points a sample
    sim = sim_linear.run(loop, steps, tau_d=lambda k: np.ones(1), substeps=sub)
    fine = float(np.max(sim["tau_k_fine"]))
    assert info.peak >= fine * (1 - 1e-15)  # one rounding of the fine simulation's own
    assert info.peak - fine <= 1e-6 * fine
    t = np.arange(steps) * float(loop.law.period_s)
    assert np.allclose(loop.step(t).torque, sim["tau_k"][:, 0], rtol=0, atol=1e-11)


@pytest.mark.parametrize("name", ["fsft", "pd", "cpid", "mrac"])
def test_ideal_figures_match_python_control(problem, name):
    """The ideal loop's figures against python-control's step_info on its transfer function, on a fine grid."""
    import control

    loop = closed_loop(name, problem.ideal())
    info = loop.step_info()
    horizon = 1e-3 * info.settling_time_ms * 1.5
    t = np.linspace(0.0, horizon, 200001)
    ref = control.step_info(loop.tf("H"), T=t)
    assert info.overshoot_pct == pytest.approx(ref["Overshoot"], rel=1e-6)
    assert info.peak_time_ms == pytest.approx(1e3 * ref["PeakTime"], abs=2e3 * (t[1] - t[0]))
    assert info.rise_time_ms == pytest.approx(1e3 * ref["RiseTime"], abs=2e3 * (t[1] - t[0]))
    assert info.settling_time_ms == pytest.approx(1e3 * ref["SettlingTime"], abs=2e3 * (t[1] - t[0]))
    y = control.step_response(loop.tf("H"), T=t[:2001]).outputs
    assert np.allclose(loop.step(t[:2001]).torque, y, rtol=0, atol=1e-9)


def test_settling_band_changes_the_settling_time(problem):
    loop = closed_loop("pd", problem)
    wide, narrow = loop.step_info(0.1), loop.step_info(0.01)
    assert wide.settling_time_ms < loop.step_info().settling_time_ms < narrow.settling_time_ms
    y = loop.step(np.array([1e-3 * narrow.settling_time_ms])).torque[0]
    assert abs(y - narrow.steady_state_value) == pytest.approx(0.01 * narrow.steady_state_value, rel=1e-9)


def test_unstable_loop_has_nan_figures(problem):
    from sea_tune.model.gains import TorqueFeedbackGains

    loop = closed_loop("pd", problem, TorqueFeedbackGains(KP=200.0, KD=5.0))
    assert not loop.stable
    info = loop.step_info()
    assert not info.stable and math.isnan(info.overshoot_pct)
    assert info.to_dict()["overshoot_pct"] is None


@pytest.mark.parametrize("band", [0.0, 1.0, -0.1, math.nan, math.inf, 2.0])
def test_bad_settling_band_is_refused(band):
    with pytest.raises(ParameterError, match="settling_band"):
        check_settling_band(band)


@pytest.mark.parametrize("text", ["0", "1", "1.5", "-0.02", "nan", "inf", "two"])
def test_cli_bad_settling_band_exits_2_with_one_line(capsys, text):
    code = main(["analyze", "--settling-band", text])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--settling-band" in err and "Traceback" not in err


def test_cli_analyze_prints_the_step_figures(capsys):
    code = main(["analyze", "--controller", "pd", "cpid", "--settling-band", "0.05", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    d = json.loads(out)
    assert [r["step"]["settling_band"] for r in d["controllers"]] == [0.05, 0.05]
    code = main(["analyze", "--controller", "pd", "--ideal"])
    out, _ = capsys.readouterr()
    assert code == 0 and "overshoot %" in out and "settling within 2 %" in out


def test_step_info_round_trips_through_json(problem):
    info = closed_loop("fsft", problem).step_info()
    d = json.loads(json.dumps(info.to_dict()))
    assert StepInfo(**d) == info
