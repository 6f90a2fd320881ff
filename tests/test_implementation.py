"""Issue 7 acceptance: the implementation model (1 kHz, one sample of delay, 160 Hz derivative filter, leak 0.999).

Every figure here is on the default problem, whose ``[implementation]`` table is
the paper's hardware, unless a test says ``ideal``. Expensive pieces are module
fixtures, computed once: the default ``analyze`` and one ``solve`` per
controller. Figures quoted in docstrings were measured on this code.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sim_linear as sim

import sea_tune as st
from sea_tune.analysis.metrics import impedance_db_mean
from sea_tune.analysis.port import SampledPort
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.analysis.series import expm1_series, series_expansion
from sea_tune.cli.main import main
from sea_tune.exact.interval import certify_nonnegative
from sea_tune.model.problem import problem_from_dict
from sea_tune.tuning.solve import solve
from sea_tune.tuning.spec import TuneSpec, default_bounds

ROOT = Path(__file__).resolve().parents[1]
PROB = st.default_problem()
IDEAL = PROB.ideal()
TEXT = (ROOT / "problems" / "symbitron.toml").read_text()
NAMES = tuple(st.CONTROLLERS)
ADDONS = ("pd-dob", "fsft-dob", "pd-af", "fsft-af")
W = 2 * math.pi


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def without_implementation(text: str) -> str:
    """The problem file with its [implementation] table (header, keys and comments) deleted."""
    out = re.sub(r"\[implementation\][^\[]*", "", text)
    assert "[implementation]" not in out and "sample_hz" not in out and "[cpid]" in out
    return out


@pytest.fixture(scope="module")
def reports() -> dict[str, st.LoopSummary]:
    """``sea-tune analyze`` of the nine controllers on the implementation model (about 7 s)."""
    return {r.name: r for r in st.analyze(PROB).controllers}


@pytest.fixture(scope="module")
def tuned():
    """``tuned(name)``: the nominal ``solve`` of a controller (``tune.robustness = 0``: the problem's delay and one
    more sample, the design this module's figures describe), computed once (3-25 s each, 80 s for the nine). The
    robust default is tests/test_robust_default.py's."""
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = solve(PROB, name, TuneSpec(robustness=0.0))
        return cache[name]

    return get


# ---------------------------------------------------------------- --ideal changes nothing

# NOTES.md "Reference values": the analytic gains, and the exact marginal alpha of the continuous model
TABLE2 = {
    "fsft": {"KP": 20.738, "KD": 0.16183},
    "fsfm": {"KP": 20.738, "KD": 248.40},
    "pd": {"KP": 2.7199, "KD": 0.095122},
    "mrac": {"KP": 21.738, "KD": 0.23172, "KC": 0.069890},
}
ALPHA_IDEAL = {"pd-dob": 0.6485, "fsft-dob": 0.3498, "pd-af": 0.8196, "fsft-af": 0.49997}
ALPHA_DIGITS = {"pd-dob": 5e-5, "fsft-dob": 5e-5, "pd-af": 5e-5, "fsft-af": 5e-6}  # half a unit of the printed digit


def test_ideal_is_the_problem_without_its_implementation_table(tmp_path, capsys):
    """``--ideal`` (CLI) and ``ideal=True`` (API) give, to the last bit, what the same file without its
    [implementation] table gives: the continuous model of the paper's Section 3."""
    plain = tmp_path / "continuous.toml"
    plain.write_text(without_implementation(TEXT))
    assert st.load_problem(plain).implementation is None
    code, out, err = cli(capsys, "analyze", "--ideal", "--json")
    assert code == 0, err
    code2, out2, err2 = cli(capsys, "analyze", "--problem", str(plain), "--json")
    assert code2 == 0, err2
    a, b = json.loads(out), json.loads(out2)
    assert a == b
    assert a["model"] == "ideal" and a["implementation"] is None
    assert a == json.loads(json.dumps(st.analyze(PROB, ideal=True).to_dict()))


def test_ideal_reproduces_table2_and_the_exact_alpha(tmp_path):
    res = {r.name: r for r in st.analyze(PROB, ideal=True).controllers}
    for name, gains in TABLE2.items():
        for k, v in gains.items():
            assert res[name].gains[k] == pytest.approx(v, rel=5e-5), (name, k)
        assert res[name].bandwidth_hz == pytest.approx(30.0, rel=1e-4)
    assert res["cpid"].bandwidth_hz == pytest.approx(32.73, abs=5e-3)
    assert res["cpid"].resonance_peak_db == pytest.approx(1.237, abs=5e-4)
    assert res["pd"].resonance_peak_db == pytest.approx(1.175, abs=5e-4)
    for name, alpha in ALPHA_IDEAL.items():
        assert res[name].gains["alpha"] == pytest.approx(alpha, abs=ALPHA_DIGITS[name]), name
    assert all(r.passive and r.stable and r.model == "ideal" for r in res.values())


def test_ideal_cpid_tuned_result(capsys):
    """``sea-tune solve --ideal`` tunes the continuous model of Section 3.

    Before issue 8 it returned a local optimum (KPo 2.1721, KIo 0.10291, KDo 0.05044, KPi 1.6984,
    KIi 14.687: 1.516 against 5.315 dB on a 200-point log grid, "3.80 dB lower"), found or missed
    depending on the seed. Every solve now also starts from a fixed Halton design, which reaches a
    better certified optimum about 10x out in the integral gains: 0.5202 against 5.2981 dB on the exact
    log-frequency mean (Gauss-Legendre, metrics.log_band_nodes), 4.79 dB lower on the old grid. The old
    design stays certified and worse."""
    code, out, err = cli(capsys, "solve", "--ideal", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "optimal" and d["model"] == "ideal" and d["implementation"] is None
    g = st.CPIDGains(**d["gains"])
    for k, v in {"KPo": 0.99285, "KIo": 5.7187, "KDo": 0.019032, "KPi": 4.4590, "KIi": 18.224}.items():
        assert getattr(g, k) == pytest.approx(v, rel=5e-4), k
    assert d["objective"] == pytest.approx(0.5202, abs=5e-5)
    assert d["impedance_db_mean"] == pytest.approx(d["objective"], abs=1e-12)
    assert d["reference"]["report"]["impedance_db_mean"] == pytest.approx(5.2981, abs=5e-5)
    f = np.logspace(-1, 1, 200)
    mean_db = lambda gains: float(np.mean(20 * np.log10(st.closed_loop("cpid", IDEAL, gains).Z.mag(W * f))))  # noqa: E731
    assert mean_db(IDEAL.cpid) - mean_db(g) == pytest.approx(4.79, abs=5e-3)
    old = st.CPIDGains(KPo=2.1721, KIo=0.10291, KDo=0.05044, KPi=1.6984, KIi=14.687)
    assert mean_db(IDEAL.cpid) - mean_db(old) == pytest.approx(3.80, abs=5e-3)
    assert mean_db(g) < mean_db(old) - 0.9


# ------------------------------------------------------------------ simulation cross-check

F_LOW = np.array([0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 49.5])  # below sample_hz / 20
F_HIGH = np.array([60.0, 80.0, 99.5])  # up to sample_hz / 10


@pytest.mark.parametrize("name", NAMES)
def test_simulation_identifies_the_model(name):
    """H and Z identified by sines from the samples of an independent linear simulation (tests/sim_linear.py:
    the discrete controller stepped, the plant integrated exactly between samples, the delay a buffer)
    against the analytic implementation model: within 1 % and 1 deg below sample_hz/20, 2 % and 2 deg up
    to sample_hz/10. Measured: at most 4.9e-5 and 1.3e-3 deg below 50 Hz, 6.5e-4 and 0.010 deg up to
    100 Hz, for every controller (the samples also see the hold's images, which the fundamental leaves out)."""
    loop = st.closed_loop(name, PROB)
    assert isinstance(loop, SampledLoop)
    f = np.concatenate([F_LOW, F_HIGH])
    settle = 6.0 if name == "cpid" else 1.0  # cpid's leaky outer integrator: closed-loop poles at -1.43 rad/s
    h, z = sim.identify_hz(loop, f, settle_s=settle, window=2000)
    low = f <= PROB.implementation.sample_hz / 20
    for which, got in (("H", h), ("Z", z)):
        r = got / getattr(loop, which)(W * f)
        mag, ph = np.abs(np.abs(r) - 1), np.abs(np.angle(r, deg=True))
        assert np.max(mag[low]) < 0.01 and np.max(ph[low]) < 1.0, (which, mag, ph)
        assert np.max(mag) < 0.02 and np.max(ph) < 2.0, (which, mag, ph)
        # far inside the budget: the model is the fundamental, not an approximation of it
        assert np.max(mag[low]) < 1e-3 and np.max(ph[low]) < 0.01, (which, mag, ph)


def test_model_is_the_exact_fundamental_not_the_naive_one():
    """The analysis's H is the exact steady-state fundamental of the continuous spring torque (the hold's
    images fold back through the sampled torque feedback): the simulation's Fourier coefficient of the
    continuous torque matches it to 1e-6. The naive fundamental (plant at jw times the hold, controller at
    exp(jwT)) is off by 1.3 % and 1 deg below 100 Hz for FSFm, whose motor-velocity feedback is unfiltered."""
    loop = st.closed_loop("fsfm", PROB)
    f = np.array([5.0, 20.0, 50.0, 80.0, 100.0])
    w = W * f
    exact = sim.identify(loop, "H", f, settle_s=0.3, window=1000, continuous=True, substeps=8)
    r = exact / loop.H(w)
    assert np.max(np.abs(r - 1)) < 1e-6
    law, j, b, k = loop.law, loop.plant.inertia, loop.plant.damping, loop.plant.stiffness
    th, s = w * law.period_s, 1j * w
    z = np.exp(1j * th)
    ev = lambda p: np.polyval([float(c) for c in p[::-1]], z)  # noqa: E731
    hold = (1 - np.exp(-1j * th)) / (1j * th) * z ** (-law.delay_samples)
    naive = k * hold * ev(law.nums["d"]) / ((j * s * s + b * s + k) * ev(law.den) + hold * (k * ev(law.nums["t"]) + s * ev(law.nums["q"])))
    rn = naive / loop.H(w)
    assert 0.01 < np.max(np.abs(np.abs(rn) - 1)) < 0.015
    assert 0.5 < np.max(np.abs(np.angle(rn, deg=True))) < 1.2


@pytest.mark.parametrize("name", NAMES)
def test_noise_rms_matches_simulation(name, reports):
    """Noise convention: a sensor's white noise of standard deviation sigma on each sample (at sample_hz)
    has the flat one-sided PSD sigma^2 / f_N up to the Nyquist frequency f_N, so the model's
    rms^2 = (sigma^2 / f_N) int_0^f_N |T|^2 df. Two simulations of the sampled torque: seeded Gaussian noise
    on each sensor alone (64 runs of 2 s: within 5 %; measured within 1.2 %), and the exact variance
    sigma^2 sum_k h_k^2 from the response h to one noise sample (within 1e-3; measured within 2.2e-4)."""
    loop = st.closed_loop(name, PROB)
    rep = reports[name]
    sensors = list(loop.controller.sensors)
    ch, n = 64, 2000
    settle = 1000 if name == "cpid" else 500  # cpid's slow closed-loop poles, -1.43 rad/s
    rng = np.random.default_rng(20260107)
    noise = {s: np.zeros((settle + n, ch * len(sensors))) for s in sensors}
    for i, s in enumerate(sensors):
        noise[s][:, i * ch:(i + 1) * ch] = PROB.sensors.sigma(s) * rng.standard_normal((settle + n, ch))
    tau = sim.run(loop, settle + n, noise=noise, channels=ch * len(sensors))["tau_k"][settle:]
    for i, s in enumerate(sensors):
        rms = math.sqrt(float(np.mean(tau[:, i * ch:(i + 1) * ch] ** 2)))
        assert rms == pytest.approx(rep.noise_rms[s], rel=0.05), s
        exact = PROB.sensors.sigma(s) * math.sqrt(sim.impulse_energy(loop, s, 4000 if name == "cpid" else 500))
        assert exact == pytest.approx(rep.noise_rms[s], rel=1e-3), s


# ---------------------------------------------------- the analytic tunings on the default band


def dense_min_re_z(loop: SampledLoop, hi_hz: float) -> float:
    """Smallest Re Z of the exact exp(-jwT) response on a dense grid of [0, hi_hz] (cross-check, not proof)."""
    f = np.concatenate([np.linspace(0.0, hi_hz, 20001), hi_hz * np.logspace(-6, 0, 2000)])
    return float(np.min(loop.Z(W * f).real))


@pytest.mark.parametrize("name", NAMES)
def test_analytic_tunings_are_stable_and_passive_on_the_default_band(name, reports):
    """fsft, fsfm, pd, mrac and the Table 2 cascaded PID (and the add-ons at their proved alpha_max) are
    exactly stable and proved passive on [0, sample_hz/20] = [0, 50] Hz; a dense grid agrees. Each stops
    being passive somewhere above the band, below Nyquist (measured 70-81 Hz)."""
    rep = reports[name]
    assert rep.model == "implementation" and rep.valid_below_hz == 500.0
    assert rep.stable and rep.passive, rep.passivity
    assert tuple(rep.passivity_band_hz) == (0.0, 50.0)
    assert rep.min_re_z >= 0.0
    loop = st.closed_loop(name, PROB)
    assert dense_min_re_z(loop, 50.0) >= -1e-9
    assert rep.first_nonpassive_hz is not None and 50.0 < rep.first_nonpassive_hz < 500.0
    above = rep.first_nonpassive_hz * (1 + 1e-6)
    assert loop.Z(W * np.array([above])).real[0] < 0
    assert not loop.passivity((0.0, min(above * 1.01, 499.0))).passive
    if name in ("fsft", "cpid", "pd", "mrac"):  # Re Z smallest at DC: reported there, not where rounding dips
        assert rep.min_re_z_hz == 0.0 and rep.min_re_z == pytest.approx(loop.Z.dc_gain, rel=1e-12)
    if name == "cpid":  # leaky integrators: a finite Z(0), about 0.75 N m s/rad, instead of Z -> 0
        assert loop.Z.dc_gain == pytest.approx(0.7528, abs=5e-5)


# ------------------------------------------------------------------ the paper's 40 Hz finding


def test_paper_40hz_finding(tmp_path, capsys):
    """Table 3's 40 Hz settings (a 40 Hz target; cascaded PID K_Pi = 8, K_Ii = 4) through ``analyze --json``:
    FSFt and MRAC unstable (spectral radius 1.0005 and 1.0477, delay margin 0), FSFm 1.499 ms of delay
    margin against PD-DOB 3.124 and the cascaded PID 2.927 ms, as the paper's hardware ordered them.
    The continuous model (--ideal) finds every loop stable (2.99, 2.99, 2.62, 6.22, 5.96 ms)."""
    text = TEXT.replace("bandwidth_hz = 30.0", "bandwidth_hz = 40.0").replace("KPi = 6.0", "KPi = 8.0").replace("KIi = 3.0", "KIi = 4.0")
    path = tmp_path / "table3_40hz.toml"
    path.write_text(text)
    names = ["fsft", "fsfm", "mrac", "pd-dob", "cpid"]
    code, out, err = cli(capsys, "analyze", "--problem", str(path), "--controller", *names, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["implementation"]["sample_hz"] == 1000.0
    c = {r["name"]: r for r in doc["controllers"]}
    assert c["cpid"]["gains"]["KPi"] == 8.0 and c["cpid"]["gains"]["KIi"] == 4.0
    radius = {n: max(math.exp(re * 1e-3) for re, _ in c[n]["poles"]) for n in names}
    for n in ("fsft", "mrac"):
        assert c[n]["stable"] is False and c[n]["passive"] is False and c[n]["margins"]["delay_ms"] == 0.0
    assert radius["fsft"] == pytest.approx(1.0005, abs=5e-5) and radius["mrac"] == pytest.approx(1.0477, abs=5e-5)
    for n in ("fsfm", "pd-dob", "cpid"):
        assert c[n]["stable"] is True and radius[n] < 1
    d = {n: c[n]["margins"]["delay_ms"] for n in names}
    assert max(d["fsft"], d["fsfm"], d["mrac"]) < min(d["pd-dob"], d["cpid"])
    assert (d["fsfm"], d["pd-dob"], d["cpid"]) == pytest.approx((1.499, 3.124, 2.927), abs=5e-4)
    # the delay margin against the exact test at whole samples: stable with floor(margin / T) more, not ceil
    prob = st.load_problem(path)
    for n in ("fsfm", "pd-dob", "cpid"):
        loop = st.closed_loop(n, prob, st.get_controller(n).gains_from_dict(c[n]["gains"]))
        extra = d[n] / 1e3 / loop.period_s
        assert loop.stable_with_delay(1 + math.floor(extra)) and not loop.stable_with_delay(1 + math.ceil(extra)), n
    code, out, err = cli(capsys, "analyze", "--problem", str(path), "--controller", *names, "--json", "--ideal")
    assert code == 0, err
    ideal = {r["name"]: r for r in json.loads(out)["controllers"]}
    assert all(r["stable"] for r in ideal.values())
    assert [round(ideal[n]["margins"]["delay_ms"], 2) for n in names] == [2.99, 2.99, 2.62, 6.22, 5.96]


# --------------------------------------------------------------------------- alpha flips

ALPHA_IMPL = {"pd-dob": 0.6315, "fsft-dob": 0.3069, "pd-af": 0.7779, "fsft-af": 0.4081}


@pytest.mark.parametrize("name", ADDONS)
def test_alpha_flips_around_the_implementation_alpha_max(name, reports):
    """The proved alpha_max of the sampled loop (passive on [0, 50] Hz and stable): the verdict flips between
    alpha_max - 1e-3 and alpha_max + 1e-3, and alpha_max lies below the continuous one (0.6315 < 0.6485,
    0.3069 < 0.3498, 0.7779 < 0.8196, 0.4081 < 0.5000)."""
    g = st.get_controller(name).gains_from_dict(reports[name].gains)
    assert g.alpha == pytest.approx(ALPHA_IMPL[name], abs=5e-5)
    assert g.alpha < ALPHA_IDEAL[name] - 0.01
    verdicts = []
    for a in (g.alpha - 1e-3, g.alpha, g.alpha + 1e-3):
        p = SampledLoop(name, PROB, replace(g, alpha=a)).passivity()
        assert p.decided, p.reason
        verdicts.append(p.passive)
    assert verdicts == [True, True, False]
    below = SampledLoop(name, PROB, replace(g, alpha=g.alpha - 1e-3))
    above = SampledLoop(name, PROB, replace(g, alpha=g.alpha + 1e-3))
    assert dense_min_re_z(below, 50.0) >= -1e-9
    assert not above.stable or dense_min_re_z(above, 50.0) < 0


# -------------------------------------------------------- Colgate and Schenkel's virtual wall

T_WALL = 1e-3
WALLS = [(2000.0, 0.0, T_WALL), (2000.0, 2.0, T_WALL), (2000.0, -2.0, T_WALL), (5000.0, 0.5, T_WALL),
         (500.0, -0.3, T_WALL), (8000.0, 1.0, 5e-4)]


def wall(b: float, K: float, B: float, T: float, m: float = 1.0) -> SampledPort:
    """A mass-damper (m, physical damping b) with a held discrete PD wall on its sampled position:
    F = m s v + b v + hold(C(z) x_k), C = K + B (z - 1)/(T z), x = v / s."""
    return SampledPort(g0=([b, m], [1]), gu=([1], [1]), gy=([1], [0, 1]), controller=([-B, K * T + B], [0, T]), period_s=T)


def colgate_verdict(b: float, K: float, B: float, T: float):
    """Colgate and Schenkel's sampled-data condition (J. Robotic Systems 14, 1997, eq. 17), decided by the
    same ball-arithmetic certificate: passive iff ``b >= T Re[(1 - e^{-j theta}) C(e^{j theta})] / (2 (1 - cos theta))``
    on [0, pi], that is ``Re F >= 0`` for the entire ``F = 2 b (1 - e^{-j theta}) - T (1 - e^{-j theta}) C``."""
    import flint

    def value(c: float, t0, n: int):
        th = flint.acb_series([flint.acb(c) + flint.acb(t0), 1], prec=n)
        one_m = -expm1_series(flint.acb(0, -1) * th, n)  # 1 - exp(-j theta)
        return 2 * b * one_m - T * K * one_m - B * one_m * one_m

    def values(th: np.ndarray) -> np.ndarray:
        e = 1 - np.exp(-1j * th)
        return (2 * b * e - T * K * e - B * e * e).real

    return certify_nonnegative(series_expansion(value), values, 0.0, math.pi, value_at_lo=0, even_at_lo=True)


def fundamental_bound(K: float, B: float, T: float) -> float:
    """The smallest b for which the fundamental response is passive up to Nyquist, from its closed form
    ``Re Z = b - (1 - cos theta)/theta^2 (K T - 2 B cos theta)``: the sup over (0, pi]."""
    th = np.linspace(1e-4, math.pi, 400001)
    g = 2 * np.sin(th / 2) ** 2 / th**2 * (K * T - 2 * B * np.cos(th))
    return max(K * T / 2 - B, float(np.max(g)))  # the first is the limit at theta -> 0


@pytest.mark.parametrize(("K", "B", "T"), WALLS)
def test_colgate_schenkel_virtual_wall(K, B, T):
    """Colgate & Schenkel: a ZOH virtual wall is passive iff b > K T / 2 + |B|. Their condition, decided by
    sea_tune's certificate (exact.interval), flips there (b * (1 -/+ 1e-3)).

    sea_tune certifies the fundamental response (SampledPort, the code that proves the SEA loops): for a
    sinusoidal velocity alone. It flips at sup (1 - cos theta)/theta^2 (K T - 2 B cos theta), which is
    K T / 2 + |B| for B <= 0 (the worst case at DC) and lower for B > 0: there Colgate's worst case is a
    velocity with energy at a frequency and its aliases at once (theta near pi), which a sinusoid of one
    frequency does not have. So the fundamental's verdict is necessary for the sampled port's, not
    sufficient; for B = 2 N s/m, K T = 2 N s/m it accepts b = 1.5 where the port needs b > 3."""
    cs = K * T / 2 + abs(B)
    assert [colgate_verdict(cs * (1 + e), K, B, T).ok for e in (-1e-3, 1e-3)] == [False, True]
    fb = fundamental_bound(K, B, T)
    verdicts = [wall(fb * (1 + e), K, B, T).passivity() for e in (-1e-3, 1e-3)]
    assert [v.ok for v in verdicts] == [False, True], verdicts
    if B <= 0:
        assert fb == pytest.approx(cs, rel=1e-12)
    else:
        assert fb < cs * (1 - 0.2)
        b = 0.5 * (fb + cs)  # between the two: the fundamental is passive, the sampled port is not
        assert wall(b, K, B, T).passivity().ok and colgate_verdict(b, K, B, T).ok is False
    # the port's fundamental response is the closed form
    th = np.linspace(1e-3, math.pi * (1 - 1e-9), 1001)
    z = wall(1.7, K, B, T).Z(th / T)
    assert np.allclose(z.real, 1.7 - 2 * np.sin(th / 2) ** 2 / th**2 * (K * T - 2 * B * np.cos(th)), rtol=0, atol=1e-9)


def test_wall_fundamental_is_what_a_sinusoid_measures():
    """The wall's fundamental Z against a direct computation: a sampled sinusoidal position, the discrete
    PD, the held force's first Fourier coefficient over one period (quadrature), plus m s + b."""
    K, B, T, m, b = 2000.0, 2.0, T_WALL, 1.0, 1.7
    port = wall(b, K, B, T, m)
    for f in (4.0, 50.0, 200.0, 250.0):  # whole samples per period
        w = W * f
        n = int(round(1 / (f * T)))  # samples per period (whole for these f)
        k = np.arange(-4, n)  # the PD needs the previous sample
        x = np.exp(1j * w * k * T) / (1j * w)  # position of v = exp(jwt)
        u = K * x[1:] + B * (x[1:] - x[:-1]) / T  # u_k for k = -3 .. n-1
        u = u[3:]  # k = 0 .. n-1
        # the held force: u_k on [kT, (k+1)T); its coefficient at w: (1/P) int u e^{-jwt} dt
        coef = np.sum(u * (np.exp(-1j * w * np.arange(n) * T) - np.exp(-1j * w * (np.arange(n) + 1) * T)) / (1j * w)) / (n * T)
        assert port.Z(np.array([w]))[0] == pytest.approx(b + 1j * w * m + coef, rel=1e-12)


# ----------------------------------------------------------------- tuning on the default problem


@pytest.mark.parametrize("name", NAMES)
def test_tuned_designs_are_certified_at_delay_n_and_n_plus_1(name, tuned):
    """Every default solve returns optimal (3-25 s each); each design, checked apart from the tuner's own
    checks, is exactly stable with 1 and 2 samples of delay and proved passive on [0, 50] Hz at both (a
    dense grid agrees), and no free gain sits at its default bound (a factor 100 either side of the
    reference; alpha in [1e-4, 1]) unless ``binding`` names it."""
    res = tuned(name)
    assert res.status == "optimal", res.message
    assert res.implementation == PROB.implementation.to_dict()
    for delay in (1, 2):
        loop = SampledLoop(name, PROB, res.gains, PROB.implementation.with_delay(delay))
        assert loop.stable_with_delay(delay) and loop.stable
        p = loop.passivity()
        assert p.passive and p.band_hz == (0.0, 50.0), (delay, p.reason)
        assert dense_min_re_z(loop, 50.0) >= -1e-9, delay
    # the reported delay margin against the exact test at whole samples: stable with floor(margin / T) more, not ceil
    loop = SampledLoop(name, PROB, res.gains)
    extra = res.report.margins["delay_ms"] / 1e3 / loop.period_s
    assert 1.0 <= extra < 100.0
    assert loop.stable_with_delay(1 + math.floor(extra)) and not loop.stable_with_delay(1 + math.ceil(extra))
    ref = res.reference.gains
    free = [n for n in st.get_controller(name).tunable if ref[n] > 0 or n == "alpha"]
    got = res.gains.as_dict()
    for n in free:
        lo, hi = default_bounds(n, ref[n])
        if abs(math.log(got[n] / lo)) < 1e-3:
            assert any(b.startswith(f"bound:{n}>=") for b in res.binding), (n, got[n], lo, res.binding)
        if abs(math.log(hi / got[n])) < 1e-3:
            assert any(b.startswith(f"bound:{n}<=") for b in res.binding), (n, got[n], hi, res.binding)


def test_tuned_cpid_has_lower_impedance_than_table2(tuned, reports):
    """The tuned cascaded PID's mean 20 log10|Z| over 0.1-10 Hz on the implementation model: 3.0428 dB,
    against 4.8681 dB for the Table 2 gains on the same model (1.83 dB lower); a 2000-point trapezoid in
    log f agrees to 1e-4 dB."""
    res = tuned("cpid")
    band = PROB.analysis.impedance_band_hz
    assert band == (0.1, 10.0)
    table2 = st.closed_loop("cpid", PROB)
    mine = st.closed_loop("cpid", PROB, res.gains)
    assert reports["cpid"].gains == PROB.cpid.as_dict()
    assert res.report.impedance_db_mean == pytest.approx(3.0428, abs=5e-5)
    assert reports["cpid"].impedance_db_mean == pytest.approx(4.8681, abs=5e-5)
    lf = np.linspace(-1, 1, 2001)
    trap = lambda loop: float(np.trapezoid(20 * np.log10(loop.Z.mag(W * 10**lf)), lf) / 2)  # noqa: E731
    assert trap(mine) == pytest.approx(impedance_db_mean(mine.Z, band), abs=1e-4)
    assert trap(table2) == pytest.approx(impedance_db_mean(table2.Z, band), abs=1e-4)
    assert trap(mine) < trap(table2) - 1.5


def test_solve_json_has_the_implementation_keys(tuned):
    d = json.loads(tuned("cpid").to_json())
    assert d["model"] == "implementation" and d["implementation"] == PROB.implementation.to_dict()
    assert d["passivity_band_hz"] == [0.0, 50.0] and d["min_re_z"] >= 0 and isinstance(d["min_re_z_hz"], float)
    assert d["first_nonpassive_hz"] > 50.0
    assert set(d["margins"]) >= {"delay_ms", "gain_db", "phase_deg"} and d["margins"]["delay_ms"] > 0


# ------------------------------------------------------------ --response, JSON keys, validation


def test_response_json(capsys):
    code, out, err = cli(capsys, "analyze", "--controller", "pd", "cpid", "--json", "--response")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["model"] == "implementation" and doc["implementation"] == PROB.implementation.to_dict()
    for c in doc["controllers"]:
        r = c["response"]
        f = np.array(r["frequency_hz"])
        assert set(r) == {"frequency_hz", "H", "Z"} and f.size == 100
        assert np.allclose(np.diff(np.log(f)), np.log(f[1] / f[0]))  # log grid
        assert f[0] == pytest.approx(0.01) and 499.0 < f[-1] < 500.0  # up to the model's validity
        loop = st.closed_loop(c["name"], PROB, st.get_controller(c["name"]).gains_from_dict(c["gains"]))
        for which in ("H", "Z"):
            assert set(r[which]) == {"magnitude", "phase_deg"} and len(r[which]["magnitude"]) == 100
            v = getattr(loop, which)(W * f)
            assert np.allclose(r[which]["magnitude"], np.abs(v), rtol=1e-12)
            ph = np.array(r[which]["phase_deg"])
            assert np.allclose(np.exp(1j * np.radians(ph)), v / np.abs(v), atol=1e-9)
            assert np.max(np.abs(np.diff(ph))) < 180  # unwrapped
        for key in ("passivity_band_hz", "min_re_z", "min_re_z_hz", "first_nonpassive_hz", "margins", "valid_below_hz"):
            assert key in c, key
        assert c["passivity_band_hz"] == [0.0, 50.0] and c["valid_below_hz"] == 500.0
        assert set(c["margins"]) >= {"delay_ms", "gain_db", "phase_deg"}
    code, out, err = cli(capsys, "analyze", "--controller", "pd", "--json", "--response", "7", "--ideal")
    assert code == 0, err
    (c,) = json.loads(out)["controllers"]
    assert len(c["response"]["frequency_hz"]) == 7 and c["passivity_band_hz"] == [0.0, None]
    code, out, err = cli(capsys, "analyze", "--json", "--response", "1")
    assert code == 2 and "response" in err and "Traceback" not in err
    assert json.loads(out)["status"] == "error"


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("sample_hz", 0.0, r"implementation\.sample_hz must be positive"),
        ("sample_hz", -1000.0, r"implementation\.sample_hz must be positive"),
        ("sample_hz", math.inf, r"implementation\.sample_hz must be finite"),
        ("sample_hz", "fast", r"implementation\.sample_hz must be a number, got str"),
        ("delay_samples", 1.5, r"implementation\.delay_samples must be a whole number of samples >= 0, got 1\.5"),
        ("delay_samples", -1, r"implementation\.delay_samples must be a whole number"),
        ("delay_samples", True, r"implementation\.delay_samples must be a whole number"),
        ("torque_derivative_filter_hz", 500.0, r"implementation\.torque_derivative_filter_hz = 500 must be below the Nyquist"),
        ("torque_derivative_filter_hz", 0.0, r"implementation\.torque_derivative_filter_hz must be positive"),
        ("integrator_leak", 1.5, r"implementation\.integrator_leak must be at most 1"),
        ("integrator_leak", 0.0, r"implementation\.integrator_leak must be positive"),
        ("passivity_band_hz", 600.0, r"implementation\.passivity_band_hz = 600 must be at most the Nyquist"),
        ("passivity_band_hz", -5.0, r"implementation\.passivity_band_hz must be positive"),
        ("sample_rate", 1000.0, r"unknown key.*sample_rate.*sample_hz"),
    ],
)
def test_implementation_table_validation(key, value, match):
    import tomllib

    doc = tomllib.loads(TEXT)
    doc["implementation"][key] = value
    with pytest.raises(st.SeaTuneError, match=match):
        problem_from_dict(doc, "test.toml")


@pytest.mark.parametrize(("line", "key"), [("delay_samples = 1.5", "delay_samples"), ("integrator_leak = 2.0", "integrator_leak"),
                                           ("sample_hz = -1.0", "sample_hz")])
@pytest.mark.parametrize("command", ["analyze", "solve"])
def test_bad_implementation_value_exits_2_naming_the_key(tmp_path, capsys, line, key, command):
    text = re.sub(rf"^{key} = .*$", line, TEXT, count=1, flags=re.M)
    assert line in text
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, out, err = cli(capsys, command, "--problem", str(path))
    assert code == 2 and f"implementation.{key}" in err and "Traceback" not in err
    code, out, err = cli(capsys, command, "--problem", str(path), "--json")
    assert code == 2 and f"implementation.{key}" in json.loads(out)["message"]


def test_implementation_echo_and_passivity_band(tmp_path, capsys):
    """The table is echoed as given, with the band it certifies; passivity_band_hz moves the certified band."""
    text = TEXT.replace("integrator_leak = 0.999", "integrator_leak = 0.999\npassivity_band_hz = 30.0")
    path = tmp_path / "band.toml"
    path.write_text(text)
    code, out, err = cli(capsys, "analyze", "--problem", str(path), "--controller", "pd", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["implementation"] == {"sample_hz": 1000.0, "delay_samples": 1, "torque_derivative_filter_hz": 160.0,
                                     "integrator_leak": 0.999, "passivity_band_hz": 30.0}
    (c,) = doc["controllers"]
    assert c["passivity_band_hz"] == [0.0, 30.0] and c["passive"] is True


def test_sampled_loop_has_no_rational_tf_and_says_so():
    loop = st.closed_loop("fsft", PROB)
    with pytest.raises(st.ParameterError, match=r"not a rational transfer function.*ideal=True"):
        loop.tf("Z")
    with pytest.raises(st.ParameterError, match=r"unknown transfer function 'X'; valid are \['H', 'Z', 'T_torque'\]"):
        loop.tf("X")


@pytest.mark.parametrize(("args", "needle"), [
    (("analyze", "--response"), "--response adds H and Z to the JSON report"),
    (("analyze", "--json", "--response", "1000000"), "--response = 1000000 is outside the supported number of response frequencies"),
])
def test_response_user_errors(capsys, args, needle):
    code, out, err = cli(capsys, *args)
    assert code == 2 and needle in err and "Traceback" not in err


def test_absurd_delay_is_refused_up_front():
    import tomllib

    doc = tomllib.loads(TEXT)
    doc["implementation"]["delay_samples"] = 1000
    with pytest.raises(st.ParameterError, match=r"implementation\.delay_samples = 1000 is above the supported loop delay range, 0 samples to 100 samples"):
        problem_from_dict(doc, "test.toml")
    doc["implementation"]["delay_samples"] = 100
    assert problem_from_dict(doc, "test.toml").implementation.delay_samples == 100
    doc["implementation"]["sample_hz"] = 1e7
    with pytest.raises(st.ParameterError, match=r"implementation\.sample_hz = 1e\+07 is above the supported frequency range"):
        problem_from_dict(doc, "test.toml")


def test_a_decided_passivity_proof_is_kept_and_answers_the_same():
    """The proof cache (sampled.PROOFS): a second proof of the same loop and band is the first one, without
    recomputing it; an undecided verdict is not kept, and another band or margin is another question."""
    from sea_tune.analysis import sampled

    prob = st.default_problem()
    gains = st.analytic_gains("pd-dob", prob)
    loop = sampled.SampledLoop("pd-dob", prob, gains)
    first = loop.certify_re_z(0.0, 50.0)
    again = sampled.SampledLoop("pd-dob", prob, gains).certify_re_z(0.0, 50.0)
    assert again is first and first.ok
    fresh = loop._certify_re_z(0.0, 50.0, 0.0, 4000)
    assert (fresh.ok, fresh.witness, fresh.evaluations) == (first.ok, first.witness, first.evaluations)
    other = loop.certify_re_z(0.0, 40.0)
    assert other is not first
    assert loop.certify_re_z(0.0, 50.0, margin=10.0) is not first
    # the key is the law that runs, not the controller's name and gains: a loop with another law is another question
    from dataclasses import replace as _replace

    other_law = sampled.SampledLoop("pd-dob", prob, gains)
    other_law._exact_law = _replace(other_law._exact_law, den=[c * 1 for c in other_law._exact_law.den[:-1]] + [other_law._exact_law.den[-1] * 2])
    assert other_law.certify_re_z(0.0, 50.0) is not first
