"""Issue 17: the bench and the identification tell the truth.

Saturation is reported per point and makes a mostly saturated run exit 1;
the identification skips the start-up transient; logs stream in chunks, as
CSV or .npz, and chirp or multisine logs are refused; non-finite numbers are
errors; figures are written atomically with a checked extension; signals stop
simulate and identify within a second.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import sea_tune as st
from sea_tune._validate import LIMITS
from sea_tune.bench.experiments import BenchDiverged, ImpedanceId, TorqueId, simulate
from sea_tune.bench.identify import SATURATION_FRACTION, identify, identify_file
from sea_tune.bench.logs import BenchLog, LogFormatError, read_csv
from sea_tune.bench.plant import BenchSettings
from sea_tune.cli.main import main
from sea_tune.errors import ParameterError

ROOT = Path(__file__).resolve().parents[1]
PROB = st.default_problem()
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sea_tune.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def problem_with_bench(tmp: Path, bench: str) -> Path:
    p = tmp / "p.toml"
    p.write_text((ROOT / "problems" / "symbitron.toml").read_text() + "\n[bench]\n" + bench + "\n")
    return p


# ------------------------------------------------------------------ 6: saturation


def test_saturated_points_are_flagged():
    """The cascaded PID's impedance identification commands far beyond the 100 N m limit from 6 Hz up (the issue:
    6,698 N m, |Z| 250.8 against the model's 5.81 at 6.99 Hz); each point says how much of its window saturated."""
    proto = ImpedanceId.paper(1000.0)
    proto = ImpedanceId(proto.frequencies_hz[-9::4], proto.amplitudes_rad_s[-9::4])  # 2, 6 and 10 Hz
    res = simulate("impedance-id", "cpid", PROB, protocol=proto).result
    sat = [p.saturation for p in res.points]
    assert sat[0] == 0.0 and not res.points[0].saturated
    assert all(s > 0.2 for s in sat[1:]) and all(p.saturated for p in res.points[1:])
    assert res.torque_limit == 100.0 and res.saturated_points == 2 and res.mostly_saturated
    d = res.to_dict()
    assert d["points"][1]["saturated"] is True and d["saturated_points"] == 2 and d["mostly_saturated"] is True
    assert type(res).from_dict(d) == res
    lin = simulate("impedance-id", "cpid", PROB, protocol=proto, linear=True).result
    assert lin.saturated_points == 0 and all(p.saturation == 0.0 for p in lin.points)


def test_mostly_saturated_run_exits_1_and_says_why(tmp_path):
    prob = problem_with_bench(tmp_path, "torque_limit = 2.0")
    r = cli("simulate", "torque-id", "--controller", "pd", "--problem", str(prob), "--json", "--log", "h.npz",
            cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    doc = json.loads(r.stdout)
    assert doc["mostly_saturated"] and doc["saturated_points"] > 23 and doc["torque_limit_nm"] == 2.0
    assert r.stderr.count("\n") == 1 and "identified points are saturated" in r.stderr and "bench.torque_limit" in r.stderr
    # identify reads the limit from the log and does the same; --torque-limit overrides it
    r = cli("identify", "--log", "h.npz", "--kind", "torque", cwd=tmp_path)
    assert r.returncode == 1 and "SATURATED" in r.stdout and "MOSTLY SATURATED" in r.stdout, r.stderr
    r = cli("identify", "--log", "h.npz", "--kind", "torque", "--torque-limit", "1e6", "--json", cwd=tmp_path)
    assert r.returncode == 0 and json.loads(r.stdout)["saturated_points"] == 0, r.stderr


def test_saturation_threshold_is_one_percent_of_the_window():
    """A point is saturated when more than 1 % of its window's samples command more than the limit."""
    fs, f, n = 1000.0, 10.0, 2000
    k = np.arange(n)
    u = np.zeros(n)
    win = slice(n - 1500, n)  # the window: 15 periods after the 0.5 s settling skip
    for share, flagged in ((0.009, False), (0.011, True)):
        u[:] = 0.0
        u[win.start:win.start + int(round(share * 1500))] = 200.0
        log = BenchLog({"time_s": k / fs, "excitation_hz": np.full(n, f), "tau_d": np.sin(2 * np.pi * f * k / fs),
                        "tau_k": 0.5 * np.sin(2 * np.pi * f * k / fs), "tau_m": u})
        p = identify(log, "torque", torque_limit=100.0).points[0]
        assert p.periods == pytest.approx(15) and p.saturated is flagged and (p.saturation > SATURATION_FRACTION) is flagged


# ------------------------------------------------------------------ 7: settling


def test_settling_is_skipped():
    """pd-dob torque-id, linear: the paper's band above 20 Hz was off by -2.8 % and +1.02 deg with the transient
    in the window; skipping 5 periods (or 0.15 s) leaves 0.03 % (the whole band: tests/test_bench.py)."""
    loop = st.closed_loop("pd-dob", PROB)
    proto = TorqueId.paper(PROB, "pd-dob", 1000.0, band_hz=(20.0, 80.0), count=8)
    h = simulate("torque-id", "pd-dob", PROB, linear=True, protocol=proto).result
    r = h.values() / loop.H(2 * math.pi * h.frequencies_hz())
    assert np.max(np.abs(np.abs(r) - 1)) < 1e-3 and np.max(np.abs(np.angle(r, deg=True))) < 0.01
    assert all(p.periods <= 10.01 for p in h.points)  # 15 periods, of which at least 5 skipped


# ------------------------------------------------------------------ 8: logs


def _stepped_log(freqs=(5.0, 12.0), periods=20, fs=1000.0, pause=100) -> dict[str, np.ndarray]:
    parts_f, parts_x = [np.zeros(pause)], [np.zeros(pause)]
    for f in freqs:
        n = int(round(periods * fs / f))
        parts_f += [np.full(n, f), np.zeros(pause)]
        parts_x += [np.sin(2 * np.pi * f * np.arange(n) / fs), np.zeros(pause)]
    f, x = np.concatenate(parts_f), np.concatenate(parts_x)
    return {"time_s": np.arange(f.size) / fs, "excitation_hz": f, "tau_d": x, "tau_k": 0.8 * x}


def _write_csv(path: Path, cols: dict[str, np.ndarray], names=None) -> Path:
    names = names or list(cols)
    data = np.column_stack([cols[c] for c in cols])
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, fmt="%.10g", delimiter=",")
    return path


def test_npz_log_round_trip_and_decimation(tmp_path):
    sim = simulate("torque-id", "pd", PROB, protocol=TorqueId.paper(PROB, "pd", 1000.0, band_hz=(2.0, 40.0), count=4))
    sim.log.write(tmp_path / "h.npz")
    back = identify_file(tmp_path / "h.npz", "torque", torque_sigma=PROB.sensors.torque)
    assert back == sim.result and back.torque_limit == 100.0
    assert read_csv(tmp_path / "h.npz").meta["controller"] == "pd"
    dec = sim.log.decimated(2)
    assert len(dec) == (len(sim.log) + 1) // 2 and dec.meta["sample_hz"] == "500" and dec.meta["decimated_every"] == "2"


def test_column_names_are_case_insensitive(tmp_path):
    cols = _stepped_log()
    p = _write_csv(tmp_path / "a.csv", cols, names=["Time_s", "EXCITATION_HZ", "Tau_D", "tau_K"])
    res = identify_file(p, "torque")
    assert [round(x.magnitude, 9) for x in res.points] == [0.8, 0.8]
    q = _write_csv(tmp_path / "b.csv", {**cols, "x": cols["tau_k"]}, names=["time_s", "excitation_hz", "tau_d", "tau_k",
                                                                          "TAU_K"])
    with pytest.raises(LogFormatError, match="must name each column once .names are case-insensitive"):
        identify_file(q, "torque")


@pytest.mark.parametrize("case", ["chirp", "multisine", "no-marker"])
def test_chirp_and_multisine_logs_are_refused(tmp_path, case):
    fs, n = 1000.0, 20000
    t = np.arange(n) / fs
    if case == "chirp":  # the instantaneous frequency marked at every sample
        f = np.linspace(1.0, 50.0, n)
        x = np.sin(2 * np.pi * np.cumsum(f) / fs)
        cols = {"time_s": t, "excitation_hz": f, "tau_d": x, "tau_k": 0.9 * x}
        needle = "less than one period: a chirp or swept-sine marker"
    elif case == "multisine":  # one marker, several sines
        x = np.sin(2 * np.pi * 3 * t) + np.sin(2 * np.pi * 7 * t) + np.sin(2 * np.pi * 11 * t)
        cols = {"time_s": t, "excitation_hz": np.full(n, 3.0), "tau_d": x, "tau_k": 0.9 * x}
        needle = "is not a sine at that frequency .* a multisine or a chirp"
    else:
        x = np.sin(2 * np.pi * 3 * t)
        cols = {"time_s": t, "tau_d": x, "tau_k": 0.9 * x}
        needle = "missing column.s. excitation_hz .* not chirp or multisine logs"
    p = _write_csv(tmp_path / "c.csv", cols)
    with pytest.raises(LogFormatError, match=needle):
        identify_file(p, "torque")
    r = cli("identify", "--log", "c.csv", "--kind", "torque", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr


def test_identify_memory_does_not_grow_with_the_log(tmp_path):
    """identify streams: the peak of a log four times longer is no larger (before: the whole text, then every
    column, in memory; 3.07 GB for the paper's torque-id log)."""
    short = _stepped_log(freqs=(5.0, 12.0) * 25)  # 150,000 rows: more than two chunks
    long = {k: np.concatenate([v] * 3) for k, v in short.items()}
    long["time_s"] = np.arange(long["time_s"].size) / 1000.0
    peaks = []
    for name, cols in (("s.csv", short), ("l.csv", long)):
        p = _write_csv(tmp_path / name, cols)
        tracemalloc.start()
        res = identify_file(p, "torque")
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert len(res.points) == (50 if name == "s.csv" else 150)
    assert peaks[1] < 1.2 * peaks[0], peaks
    from sea_tune.bench.logs import open_log

    with open_log(tmp_path / "l.csv") as stream:  # read lazily: the first chunk comes before the file is read
        first = next(stream.chunks())
        assert first["time_s"].size < len(long["time_s"]) / 3


# ------------------------------------------------------------------ 13: non-finite


def test_non_finite_identification_is_an_error(tmp_path):
    cols = _stepped_log()
    cols["tau_k"] = np.where(cols["excitation_hz"] > 0, 1e308, 0.0) * np.sign(cols["tau_d"] + 1e-3)
    _write_csv(tmp_path / "big.csv", cols)
    r = cli("identify", "--log", "big.csv", "--kind", "torque", cwd=tmp_path)
    assert r.returncode == 2 and "too large for the identification's sums to stay finite" in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1 and r.stdout == ""


def test_bench_magnitudes_are_bounded(tmp_path):
    prob = problem_with_bench(tmp_path, "cogging = 1e308")
    r = cli("simulate", "impact", "--controller", "pd", "--problem", str(prob), cwd=tmp_path)
    assert r.returncode == 2 and "bench.cogging = 1e+308 is above the supported bench torque range" in r.stderr
    for field, limit in (("coulomb", "bench_torque"), ("cogging", "bench_torque"), ("torque_limit", "bench_torque"),
                         ("stribeck_velocity", "bench_velocity"), ("cogging_cycles", "bench_cycles"),
                         ("load_inertia", "inertia"), ("contact_stiffness", "stiffness")):
        lim = LIMITS[limit]
        BenchSettings(**{field: lim.high})
        with pytest.raises(ParameterError, match=rf"bench\.{field} = .* is above .*limit '{limit}'"):
            BenchSettings(**{field: lim.high * (1 + 1e-6)})
    with pytest.raises(ParameterError, match="limit 'bench_substeps'"):
        BenchSettings(substeps=10**9)
    with pytest.raises(ParameterError, match="limit 'bench_angle'"):
        BenchSettings(end_stops=(-1.0, 1e9))


def test_a_diverging_run_exits_1(tmp_path):
    """An unstable loop (the PD at 100 times its gain) with no torque limit overflows: an error, not a result."""
    from dataclasses import replace

    g = st.analytic_gains("pd", PROB)
    g = replace(g, KP=100 * g.KP)
    assert not st.closed_loop("pd", PROB, g).stable
    proto = TorqueId((2.0,), (5.0,), repetitions=20)
    with pytest.raises(BenchDiverged, match="diverged: tau_k_true is not finite from time_s = 3.3.* s .bench.torque_limit = inf"):
        simulate("torque-id", "pd", PROB, gains=g, protocol=proto, linear=True)
    (tmp_path / "g.json").write_text(json.dumps(g.as_dict()))
    r = cli("simulate", "torque-id", "--controller", "pd", "--gains", "g.json", "--linear", "--json", cwd=tmp_path)
    assert r.returncode == 1 and json.loads(r.stdout)["status"] == "diverged" and r.stderr.count("\n") == 1


# ------------------------------------------------------------------ 15: figures


@pytest.mark.parametrize("name", ["mine", "p.jpg", "x.png.bak"])
def test_bad_plot_extension_exits_2_before_the_run(tmp_path, name):
    t0 = time.monotonic()
    r = cli("simulate", "torque-id", "--controller", "pd", "--plot", name, "--log", "h.csv", cwd=tmp_path)
    assert r.returncode == 2 and "must end in .png, .svg or .pdf" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "h.csv").exists() and not list(tmp_path.iterdir())
    assert time.monotonic() - t0 < 15  # the whole torque-id takes longer: refused before it
    r = cli("identify", "--log", "h.csv", "--kind", "torque", "--plot", name, cwd=tmp_path)
    assert r.returncode == 2 and "must end in .png, .svg or .pdf" in r.stderr


def test_plots_are_written_atomically(tmp_path, monkeypatch, capsys):
    import errno

    import sea_tune._io as io_mod

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "impact", "--controller", "pd", "--plot", "f.svg"]) == 0
    assert (tmp_path / "f.svg").read_bytes().lstrip().startswith(b"<?xml")
    (tmp_path / "old.png").write_bytes(b"an earlier figure")

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(io_mod, "_write_all", full)
    capsys.readouterr()
    assert main(["simulate", "impact", "--controller", "pd", "--plot", "old.png"]) == 2
    assert "--plot: cannot write" in capsys.readouterr().err
    assert (tmp_path / "old.png").read_bytes() == b"an earlier figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.svg", "old.png"]  # no temporary file left


# ------------------------------------------------------------------ 16: signals


def _interrupt(args: list[str], cwd: Path, sig: int, after_s: float) -> tuple[subprocess.CompletedProcess, float]:
    from test_interrupts import interrupt

    return interrupt([sys.executable, "-m", "sea_tune.cli", *args], cwd, sig, after_s=after_s)


@pytest.mark.parametrize("sig", list(CODES), ids=lambda s: signal.Signals(s).name)
def test_signal_stops_simulate_within_a_second(tmp_path, sig):
    """Before: a compiled chunk of 50,000 samples ran to its end (up to 22 s) before the signal was seen."""
    r, took = _interrupt(["simulate", "torque-id", "--controller", "pd-dob", "--log", "h.csv"], tmp_path, sig, 1.5)
    name = signal.Signals(sig).name
    assert took < 1.0, f"{took:.2f} s from {name} to exit"
    assert r.returncode == CODES[sig], r.stderr
    assert r.stderr.splitlines() == [f"sea-tune simulate: interrupted by {name}; stopped without writing any file"]
    assert not list(tmp_path.iterdir())


def test_signal_stops_identify_within_a_second(tmp_path):
    """Acceptance tier (10 s to write the log); the fast tier checks the streaming in the memory test."""
    cols = _stepped_log(freqs=(5.0, 12.0) * 300)
    for i in range(11):  # 15 columns, as the simulator writes: 1.76 M rows, 317 MB, about 3.5 s to identify
        cols[f"x{i}"] = cols["tau_k"]
    _write_csv(tmp_path / "long.csv", cols)
    r, took = _interrupt(["identify", "--log", "long.csv", "--kind", "torque"], tmp_path, signal.SIGINT, 1.2)
    assert took < 1.0, f"{took:.2f} s from SIGINT to exit"
    assert r.returncode == 130 and r.stderr.count("\n") == 1, r.stderr


def test_kernel_chunks_last_a_fraction_of_a_second(monkeypatch):
    """The compiled kernel holds the interpreter while it runs, so its calls are kept to about 0.1 s each. Before:
    50,000 samples a call whatever the sub-steps, 1.2 s here at 1000 sub-steps with friction (10,000 sub-steps,
    which the limits now refuse, took 12 s)."""
    from sea_tune.bench import _kernel as K

    real, took = K.run_chunk, []

    def timed(*args):
        t0 = time.perf_counter()
        real(*args)
        took.append(time.perf_counter() - t0)

    monkeypatch.setattr(K, "run_chunk", timed)
    rig = BenchSettings(substeps=1000, coulomb=0.5, cogging=0.1, friction_smoothing=0.01)
    simulate("torque-id", "pd", PROB, protocol=TorqueId((1.0,), (5.0,), repetitions=60), settings=rig)
    assert len(took) > 5 and max(took[1:]) < 0.35, took  # the first call also loads the compiled code
