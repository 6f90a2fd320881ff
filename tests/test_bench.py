"""The virtual test bench: the linear bench against the analysis, the nonlinear plant, the protocols."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune.bench.experiments import ImpedanceId, TorqueId, simulate
from sea_tune.bench.plant import BenchSettings

PROB = st.default_problem()
PROB_FILE = Path(__file__).resolve().parents[1] / "problems" / "symbitron.toml"


@pytest.mark.parametrize("name", st.PAPER_CONTROLLERS)
def test_linear_bench_equals_analysis(name):
    """Issue 10 acceptance, over the whole band since issue 17: with --linear the paper's torque identification
    (whole protocol, 0.05-80 Hz) matches the analysis within 1 % and 1 deg, and the impedance identification Z
    up to 10 Hz. The reference is the sampled loop's H and Z, the functions ``sea-tune analyze --response``
    tabulates.

    Measured (this machine): H within 0.027 % and 0.0003 deg for eight of the nine, MRAC 0.09 % and 0.54 deg
    (its lightly damped 72 Hz mode, 29 1/s, still rings at 80 Hz after the 0.15 s settling skip); Z within
    5e-6 and 2e-4 deg. Before the settling skip (the whole 15 periods): pd-dob -2.8 % and +1.02 deg at 26-80 Hz.
    """
    loop = st.closed_loop(name, PROB)
    h = simulate("torque-id", name, PROB, linear=True).result
    f = h.frequencies_hz()
    assert f.size == 47 and f[0] == pytest.approx(0.05, rel=1e-3) and f[-1] == pytest.approx(80.0, rel=3e-3)
    r = h.values() / loop.H(2 * math.pi * f)
    assert np.max(np.abs(np.abs(r) - 1)) < 0.01
    assert np.max(np.abs(np.angle(r, deg=True))) < 1.0
    z = simulate("impedance-id", name, PROB, linear=True).result
    fz = z.frequencies_hz()
    assert fz.size == 21 and fz[-1] == pytest.approx(10.0)
    rz = z.values() / loop.Z(2 * math.pi * fz)
    assert np.max(np.abs(np.abs(rz) - 1)) < 0.01
    assert np.max(np.abs(np.angle(rz, deg=True))) < 1.0


def test_linear_bench_is_exact_in_steady_state():
    """Skipping the transient, the linear bench agrees with the analysis to 1e-6 up to 20 Hz: the plant's
    exact propagation leaves nothing but the identification window to explain the 1 % budget above.
    (Higher up the samples also see the hold's images folded back, 1.6e-5 at 40 Hz, which the analysis's
    continuous fundamental leaves out.) ``linear=True`` turns off whatever friction, cogging, saturation and
    quantisation the settings have, the extra viscous friction too: the plant is then the analysis's."""
    loop = st.closed_loop("pd-dob", PROB)
    paper = TorqueId.paper(PROB, "pd-dob", 1000.0, band_hz=(2.0, 20.0), count=4)
    proto = TorqueId(paper.frequencies_hz, paper.amplitudes_nm, repetitions=45)
    rig = BenchSettings(viscous=0.5, coulomb=1.0, stiction=1.5, friction_smoothing=0.01, cogging=0.3, torque_limit=5.0)
    sim = simulate("torque-id", "pd-dob", PROB, linear=True, protocol=proto, settings=rig)
    from sea_tune.bench.identify import segments

    for (a, b, f), _p in zip(segments(sim.log["excitation_hz"]), sim.result.points):
        n = (b - a) // 3  # the last 15 of 45 periods
        k = np.arange(n)
        e = np.exp(-2j * math.pi * f / 1000.0 * k)
        got = np.dot(sim.log["tau_k"][b - n:b], e) / np.dot(sim.log["tau_d"][b - n:b], e)
        assert abs(got / loop.H(2 * math.pi * f) - 1) < 1e-6


def test_plant_converges_in_step_size():
    """The plant's scheme is exact for the linear part and first order for the held nonlinear forces:
    with friction, stiction and cogging on, halving the sub-step halves the error (measured: ratios
    2.06-2.34 from 2 to 64 sub-steps), and the default 10 sub-steps is within 1e-3 N m of the converged
    spring torque on a 10 N m sine."""
    from dataclasses import replace

    proto = TorqueId((2.0, 7.0), (10.0, 5.0))
    base = BenchSettings(noise=False, deflection_counts=0, motor_counts=0, coulomb=2.0, stiction=3.0,
                         friction_smoothing=0.005, cogging=0.5, cogging_cycles=50.0)

    def tau(m):
        return simulate("torque-id", "pd", PROB, settings=replace(base, substeps=m), protocol=proto).log["tau_k_true"]

    ref = tau(256)
    errs = [float(np.max(np.abs(tau(m) - ref))) for m in (4, 8, 16, 32)]
    ratios = [a / b for a, b in zip(errs[:-1], errs[1:])]
    assert all(1.8 < r < 2.6 for r in ratios), ratios
    assert float(np.max(np.abs(tau(10) - ref))) < 1.5e-3


def _problem_40hz(delay=None):
    """Table 3's 40 Hz settings: the analytic rules at 40 Hz and the cascaded PID with KPi = 8, KIi = 4."""
    from dataclasses import replace

    prob = PROB.with_bandwidth(40.0)
    prob = replace(prob, cpid=replace(prob.cpid, KPi=8.0, KIi=4.0))
    return prob if delay is None else replace(prob, implementation=prob.implementation.with_delay(delay))


def _pause_oscillation(name, prob, **kw):
    proto = TorqueId.paper(prob, name, 1000.0, band_hz=(1.0, 80.0), count=28)  # the paper's sines from 1 Hz up
    return simulate("torque-id", name, prob, protocol=proto, **kw).result.pause


@pytest.mark.parametrize(("name", "oscillates"), [("fsft", True), ("mrac", True), ("mrac frozen", True),
                                                  ("pd-dob", False), ("cpid", False), ("fsfm", False)])
def test_paper_40hz_finding(name, oscillates):
    """Issue 10 acceptance, the paper's 40 Hz finding, with its noise levels and the default implementation
    (1 kHz, one sample of delay, 160 Hz derivative filter, leak 0.999). The measure (identify.pause_oscillation):
    over the pauses between the sines, the median RMS torque in their second half is above 10 sigma of the
    torque sensor, and it persists (last quarter over third quarter at least 0.75).

    Measured: FSFt 21 sigma (persistence 0.98) and MRAC 3300 sigma (1.4; its c_hat diverges at the paper's
    rho), 23 sigma (1.02) with the adaptation frozen, so MRAC's finding does not rest on the divergence: both
    loops are unstable in the linear sampled model. PD-DOB and the cascaded PID stay at the noise floor
    (1.4 and 1.1 sigma).

    FSFm does not reproduce with the default implementation: its linear loop is stable with 1.5 ms of delay
    margin, and noise, quantisation and saturation do not use it up (1.1 sigma; ten times the noise gives ten
    times the floor, still no oscillation). What it takes is in
    test_paper_40hz_reproduces_with_three_samples_of_delay."""
    from dataclasses import replace

    prob = _problem_40hz()
    base = name.split()[0]
    assert st.closed_loop(base, prob).stable is not oscillates  # the mechanism: the linear loop's stability
    settings = replace(BenchSettings.from_problem(prob), adapt=False) if name.endswith("frozen") else None
    pause = _pause_oscillation(base, prob, settings=settings)
    assert pause.pauses == 27
    assert pause.oscillating is oscillates, pause
    if not oscillates:
        assert pause.median_rms < 2 * prob.sensors.torque  # the noise floor, not a near miss


def test_paper_40hz_reproduces_with_three_samples_of_delay():
    """With 3 samples of loop delay (2 ms more than the default: beyond FSFm's 1.5 ms delay margin) the whole
    finding reproduces: FSFm oscillates (measured 63 sigma, persistence 0.95), while the cascaded PID (8.0
    sigma, decaying: 0.52) and PD-DOB (6.8 sigma, 0.48) ring after each sine but settle. (No alpha >= 0 keeps
    PD-DOB passive at 3 samples, so it runs the design of the default delay, alpha = 0.553.) FSFt and MRAC
    are unstable already at one sample. With 2 samples FSFm keeps 0.5 ms of margin and stays at the noise
    floor (1.3 sigma)."""
    slow = _problem_40hz(delay=3)
    assert not st.closed_loop("fsfm", slow).stable
    assert _pause_oscillation("fsfm", slow).oscillating
    cpid = _pause_oscillation("cpid", slow)
    assert not cpid.oscillating and cpid.persistence < 0.75
    g = st.analytic_gains("pd-dob", _problem_40hz())
    dob = _pause_oscillation("pd-dob", slow, gains=g)
    assert st.closed_loop("pd-dob", slow, g).stable and not dob.oscillating
    two = _pause_oscillation("fsfm", _problem_40hz(delay=2))
    assert not two.oscillating and two.median_rms < 2 * slow.sensors.torque


@pytest.mark.parametrize("name", st.PAPER_CONTROLLERS)
def test_impact_passive_controllers_come_to_rest(name):
    """Issue 10 acceptance: each controller that the analysis reports stable and passive over its certified
    band (on the default problem, all nine) comes to rest after the impact, with a rebound ratio below 1.
    Measured: rebound 0.47-0.87 (PD-DOB and FSFt-DOB, the lowest impedances, rebound most), at rest 0.09-2.1 s
    after the first contact; no controller but FSFm swings back through zero once free of the stop (FSFm, the
    stiffest, 2 half-cycles decaying by 0.52; it also reaches only 2.1 rad/s, as on the paper's rig).

    MRAC is run as analyze certifies it, frozen at its converged c_hat = 1: the adaptive MRAC is a
    different, nonlinear controller that no certificate covers (test_mrac_adaptive_impact_does_not_settle)."""
    from dataclasses import replace

    loop = st.closed_loop(name, PROB)
    assert loop.stable and loop.passivity().passive
    settings = BenchSettings.from_problem(PROB)
    if name == "mrac":
        settings = replace(settings, adapt=False)
    r = simulate("impact", name, PROB, settings=settings).result
    assert r.came_to_rest and r.time_to_rest_s < 3.0
    assert r.rebound_ratio < 1.0
    assert r.approach_velocity > 1.5 and r.peak_contact_torque > 0
    assert r.zero_crossings == (2 if name == "fsfm" else 0)
    assert (r.decay_ratio is None) if name != "fsfm" else r.decay_ratio < 1


def test_mrac_adaptive_impact_does_not_settle():
    """The paper's MRAC "oscillatory response during impact tests", with the bench's default MRAC (c_hat
    adapting at Table 3's rho = 0.999, b_hat frozen): it never comes to rest within 3 s (measured: 104
    velocity reversals, rebound ratio 1.55) because c_hat diverges (to -4.4e6), which the run reports.
    Slower rates: 1e-2 still oscillates (110 reversals, rebound 1.08); 1e-3 settles but leaves c_hat at -43,
    where the frozen loop is unstable; 1e-4 settles with c_hat in [-2.9, 1.06]."""
    from dataclasses import replace

    sim = simulate("impact", "mrac", PROB)
    r = sim.result
    assert not r.came_to_rest and r.zero_crossings > 50 and r.rebound_ratio > 1
    assert sim.adaptation["adapt_c"] and sim.adaptation["frozen_loop_stable"] is False
    g = replace(st.analytic_gains("mrac", PROB), rho=1e-4)
    slow = simulate("impact", "mrac", PROB, gains=g)
    assert slow.result.came_to_rest and slow.result.rebound_ratio < 1 and slow.adaptation["frozen_loop_stable"]


def test_mrac_adaptation_runs():
    """MRAC's c_hat adapts in time with b_hat frozen (the paper's setting), and b_hat adapts when switched on.

    Table 3's rho = 0.999, read as the rate of the printed law, is not the "slow adaptation" the paper
    describes: c_hat moves tau_k by tau_k / K_P at low frequency, so the law's own rate is about
    rho lambda tau_k^2 / K_P, 3.4e3 1/s at 20 N m, above forward Euler's stability limit 2 / T = 2e3 1/s at
    1 kHz. It diverges there (c_hat to -3.6e7 within a 15 s, 1 Hz, 20 N m sine; with no delay too) and
    converges at 5 kHz without delay (limit 1e4 1/s; c_hat within 0.95-1.05). A rate of 1e-4 stays bounded
    at 1 kHz. The divergence is reported (Simulation.adaptation, frozen_loop_stable False)."""
    from dataclasses import replace

    proto = TorqueId((1.0,), (20.0,))
    quiet = BenchSettings(noise=False, deflection_counts=0, motor_counts=0)
    sim = simulate("torque-id", "mrac", PROB, protocol=proto, settings=quiet)
    c, b = sim.log["c_hat"], sim.log["b_hat"]
    assert abs(c[0] - 1.0) < 1e-3 and np.ptp(c) > 1e3 and np.all(b == 0.0)
    assert sim.adaptation["frozen_loop_stable"] is False and sim.adaptation["c_hat"]["min"] == np.min(c)
    impl = replace(PROB.implementation, sample_hz=5000.0, delay_samples=0, torque_derivative_filter_hz=800.0,
                   integrator_leak=0.999 ** 0.2)
    fast = simulate("torque-id", "mrac", replace(PROB, implementation=impl), protocol=proto,
                    settings=replace(quiet, substeps=2))
    assert 0.9 < np.min(fast.log["c_hat"]) and np.max(fast.log["c_hat"]) < 1.1 and fast.adaptation["frozen_loop_stable"]
    g = replace(st.analytic_gains("mrac", PROB), rho=1e-4)
    slow = simulate("torque-id", "mrac", PROB, gains=g, protocol=proto)
    assert 0.5 < np.min(slow.log["c_hat"]) and np.max(slow.log["c_hat"]) < 1.5 and np.ptp(slow.log["c_hat"]) > 1e-4
    both = simulate("torque-id", "mrac", PROB, gains=g, protocol=proto, settings=BenchSettings(adapt_b=True))
    assert np.ptp(both.log["b_hat"]) > 0 and both.adaptation["adapt_b"]


def test_bench_settings_are_validated():
    from sea_tune.errors import ParameterError, ProblemFileError

    with pytest.raises(ProblemFileError, match=r"unknown key\(s\) bench.frition; \[bench\] takes substeps"):
        BenchSettings.from_table({"frition": 1.0})
    with pytest.raises(ParameterError, match="bench.stiction = 1 must be at least bench.coulomb = 2"):
        BenchSettings(coulomb=2.0, stiction=1.0)
    with pytest.raises(ParameterError, match="raise bench.friction_smoothing to at least"):
        BenchSettings(coulomb=5.0, friction_smoothing=1e-5).check_steps(PROB.plant, 1000.0)
    with pytest.raises(ParameterError, match="raise bench.substeps to at least"):
        BenchSettings(contact_stiffness=1e8).check_steps(PROB.plant, 1000.0)
    with pytest.raises(ParameterError, match="bench.end_stops must have lower < 0 < upper"):
        BenchSettings(end_stops=(0.5, 1.0))


def test_bench_table_in_a_problem_file(tmp_path):
    text = (PROB_FILE.read_text() + "\n[bench]\ncoulomb = 1.5\nstiction = 2.0\nseed = 7\n")
    p = tmp_path / "p.toml"
    p.write_text(text)
    s = BenchSettings.from_problem(st.load_problem(p))
    assert (s.coulomb, s.breakaway, s.seed, s.cogging) == (1.5, 2.0, 7, 0.0)
    assert BenchSettings.from_problem(PROB) == BenchSettings()


def test_impedance_protocol_is_the_papers():
    p = ImpedanceId.paper(1000.0)
    assert len(p.frequencies_hz) == 21
    amp = dict(zip(np.round(p.frequencies_hz, 2), p.amplitudes_rad_s))
    assert (amp[0.1], amp[0.15], amp[0.3], amp[0.6], amp[1.0], amp[1.5], amp[2.0], amp[3.0], amp[10.0]) == (
        0.5, 0.5, 1.0, 1.5, 2.0, 2.5, 2.5, 3.0, 3.0)
    t = TorqueId.paper(PROB, "pd-dob", 1000.0)
    assert len(t.frequencies_hz) == 47 and set(t.amplitudes_nm) == {20.0, 10.0, 5.0}
    bands = [(f, a) for f, a in zip(t.frequencies_hz, t.amplitudes_nm)]
    assert all(a == (20.0 if f <= 1.0 else 10.0 if f <= 10.0 else 5.0) for f, a in bands)
    assert [sum(a == x for _, a in bands) for x in (20.0, 10.0, 5.0)] == [19, 15, 13] and t.repetitions == 15 and t.pause_s == 0.1
    t40 = TorqueId.paper(PROB.with_bandwidth(40.0), "mrac", 1000.0)
    assert min(t40.amplitudes_nm) == 1.0 and all(a == 1.0 for f, a in zip(t40.frequencies_hz, t40.amplitudes_nm) if f >= 16)
    d40 = TorqueId.paper(PROB.with_bandwidth(40.0), "pd-dob", 1000.0)
    assert all(a == (2.5 if f >= 16 else b) for (f, a), (_, b) in zip(zip(d40.frequencies_hz, d40.amplitudes_nm), bands))
