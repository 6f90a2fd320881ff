"""``sea-tune simulate step`` (issue 18, item 5): the bench's torque step, and with --linear the analysis' step."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sea_tune.analysis.step import sampled_step_info
from sea_tune.bench.experiments import simulate
from sea_tune.bench.step import TorqueStep
from sea_tune.cli.main import main
from sea_tune.design.rules import closed_loop
from sea_tune.errors import ParameterError
from sea_tune.model.problem import load_problem

FIGURES = ("overshoot_pct", "rise_time_ms", "settling_time_ms", "peak_time_ms", "steady_state_value", "undershoot_pct")


@pytest.fixture(scope="module")
def problem():
    return load_problem(None)


@pytest.mark.parametrize("name", ["fsft", "cpid", "pd-dob", "mrac"])
def test_linear_bench_step_is_the_analysis_step(problem, name):
    proto = TorqueStep(amplitude_nm=7.0, duration_s=1.5, pause_s=0.05)
    sim = simulate("step", name, problem, linear=True, protocol=proto)
    fs = problem.implementation.sample_hz
    start = int(round(proto.pause_s * fs))
    y_bench = np.asarray(sim.log["tau_k_true"], float)[start:] / proto.amplitude_nm
    loop = closed_loop(name, problem)
    t = np.arange(y_bench.size) / fs
    y = loop.step(t).torque
    assert np.max(np.abs(y_bench - y)) <= 1e-9 * np.max(np.abs(y))  # the same response at the samples
    final = float(np.mean(y[-(y.size // 10):]))
    mine = sampled_step_info(t, y, final)
    got = sim.result.figures
    for k in FIGURES:
        assert getattr(got, k) == pytest.approx(getattr(mine, k), rel=1e-7, abs=1e-9), k
    cont = loop.step_info()  # the continuous figures: the samples miss only what lies between them
    assert cont.peak - 0.02 <= got.peak <= cont.peak + 1e-9
    assert got.steady_state_value == pytest.approx(cont.steady_state_value, rel=0.01)  # read off the run's last tenth
    assert got.peak_time_ms == pytest.approx(cont.peak_time_ms, abs=1.0)
    assert got.rise_time_ms == pytest.approx(cont.rise_time_ms, abs=1.0)


def test_sampled_figures_on_a_known_signal():
    t = np.arange(0, 101) * 1e-3
    y = np.minimum(t / 0.05, 1.0)  # a ramp to 1 at 50 ms, no overshoot
    info = sampled_step_info(t, y, 1.0)
    assert info.overshoot_pct == 0.0 and info.undershoot_pct == 0.0
    assert info.rise_time_ms == pytest.approx(40.0)  # 10 % at 5 ms, 90 % at 45 ms
    assert info.settling_time_ms == pytest.approx(49.0)  # 98 % at 49 ms
    assert info.peak_time_ms == pytest.approx(50.0)


def test_nonlinear_bench_step_reports_the_figures(problem):
    sim = simulate("step", "pd", problem, protocol=TorqueStep(duration_s=0.5))
    d = sim.to_dict()
    assert d["experiment"] == "step" and d["protocol"]["amplitude_nm"] == 10.0
    assert all(d["step"][k] is not None for k in ("overshoot_pct", "rise_time_ms", "steady_state_value"))


def test_cli_simulate_step_linear_json(capsys):
    code = main(["simulate", "step", "--controller", "fsft", "--linear", "--json", "--settling-band", "0.05"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert d["step"]["settling_band"] == 0.05
    assert d["step"]["overshoot_pct"] == pytest.approx(closed_loop("fsft", load_problem(None)).step_info().overshoot_pct, abs=0.01)


@pytest.mark.parametrize("args", [["--settling-band", "1.2"], ["--settling-band", "nan"], ["--settling-band", "0"],
                                  ["--plot", "x.png"]])
def test_cli_simulate_step_bad_input_exits_2_with_one_line(capsys, args):
    code = main(["simulate", "step", "--controller", "pd", *args])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_settling_band_outside_step_is_refused(capsys):
    code = main(["simulate", "impact", "--controller", "pd", "--settling-band", "0.1"])
    _, err = capsys.readouterr()
    assert code == 2 and "step" in err


def test_bad_step_protocol_is_refused():
    with pytest.raises(ParameterError, match="amplitude_nm"):
        TorqueStep(amplitude_nm=-1.0)
