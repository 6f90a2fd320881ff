"""``sea-tune simulate``, ``identify`` and ``export`` as a user runs them: round trips and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sea_tune.bench.logs import BenchLog, LogFormatError, read_csv

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sea_tune.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_log_round_trip_gives_the_same_points(tmp_path):
    """Issue 10 acceptance: identification from the CSV that ``simulate --log`` writes gives exactly the
    points ``simulate`` identified directly (the CSV holds 17 significant digits)."""
    log = tmp_path / "z.csv"
    r = run("simulate", "impedance-id", "--controller", "pd-dob", "--seed", "3", "--json", "--log", str(log), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # no progress bar when stderr is not a terminal
    direct = json.loads(r.stdout)
    assert len(direct["points"]) == 21 and direct["speed_x_real_time"] > 1
    assert all({"frequency_hz", "magnitude", "phase_deg"} <= set(p) for p in direct["points"])  # the shape
    assert direct["kind"] == "impedance" and "adaptation" not in direct
    r2 = run("identify", "--log", str(log), "--kind", "impedance", "--json", cwd=tmp_path)
    assert r2.returncode == 0, r2.stderr
    assert json.loads(r2.stdout)["points"] == direct["points"]
    assert read_csv(log).meta["controller"] == "pd-dob"


def test_torque_round_trip_in_process(tmp_path):
    """The same for a torque identification with noise, through the API (a shorter protocol)."""
    import sea_tune as st
    from sea_tune.bench.experiments import TorqueId, simulate
    from sea_tune.bench.identify import identify

    prob = st.default_problem()
    sim = simulate("torque-id", "cpid", prob, protocol=TorqueId.paper(prob, "cpid", 1000.0, band_hz=(2.0, 80.0), count=12))
    path = tmp_path / "h.csv"
    sim.log.to_csv(path)
    back = identify(read_csv(path), "torque", torque_sigma=prob.sensors.torque)
    assert back == sim.result and back.pause is not None and not back.pause.oscillating


def test_simulate_impact_and_export_outputs(tmp_path):
    r = run("simulate", "impact", "--controller", "fsfm", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    for key in ("rebound_ratio", "time_to_rest_s", "zero_crossings", "decay_ratio", "peak_contact_torque"):
        assert key in doc
    out = tmp_path / "c.h"
    # the analytic pd-dob sits at its marginal alpha: float32 coefficients make it active (the export refuses)
    r = run("export", "--controller", "pd-dob", "--format", "c", "--cmsis", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 1 and "rounded to float32, lose the certificate" in r.stderr and not out.exists(), r.stderr
    r = run("export", "--controller", "fsft", "--format", "c", "--cmsis", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "arm_biquad_cascade_df1_f32" in text and "static inline float c_step" in text  # the prefix is the file's stem
    r = run("export", "--controller", "cpid", "--format", "json", cwd=tmp_path)
    assert json.loads(r.stdout)["controller"] == "cpid"


def test_simulate_mrac_reports_its_adaptation_and_takes_gains(tmp_path, capsys, monkeypatch):
    """The default MRAC (Table 3's rho = 0.999) diverges, and says so; --gains sets another rate."""
    import sea_tune as st
    from sea_tune.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "impact", "--controller", "mrac"]) == 0
    out = capsys.readouterr().out
    assert "MRAC adaptation (rho 0.999, sigma 0.001, b_hat frozen)" in out and "DIVERGED" in out
    g = {**st.analytic_gains("mrac", st.default_problem()).as_dict(), "rho": 1e-4}
    (tmp_path / "g.json").write_text(json.dumps({"gains": g}))
    assert main(["simulate", "impact", "--controller", "mrac", "--gains", "g.json", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["adaptation"]["rho"] == 1e-4 and doc["adaptation"]["frozen_loop_stable"] is True
    assert doc["came_to_rest"] and doc["rebound_ratio"] < 1


def test_plots_are_drawn(tmp_path):
    r = run("simulate", "impact", "--controller", "pd", "--plot", "impact.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "impact.png").read_bytes()[:4] == b"\x89PNG"


def test_export_reads_gains_files(tmp_path):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"gains": {"KP": 3.0, "KD": 0.1}}))  # the shape of a sea-tune solve result
    r = run("export", "--controller", "pd", "--format", "json", "--gains", str(g), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["gains"] == {"KP": 3.0, "KD": 0.1}


def test_progress_bar_only_on_a_terminal(monkeypatch, capsys):
    from sea_tune.cli import _progress as cli_sim

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert cli_sim.progress_bar("x") is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    bar = cli_sim.progress_bar("torque-id pd")
    bar(0.5)
    bar(1.0)
    err = capsys.readouterr().err
    assert "torque-id pd [" in err and "100.0%" in err and err.endswith("\n")


def _write(tmp: Path, name: str, header: str, rows: list[str]) -> Path:
    p = tmp / name
    p.write_text(header + "\n" + "\n".join(rows) + "\n")
    return p


def _sine_rows(n=3000, f=5.0, fs=1000.0, dt_at=None, drop=None):
    rows = []
    for k in range(n):
        if drop is not None and k in drop:
            continue
        t = k / fs + (0.0004 if dt_at is not None and k >= dt_at else 0.0)
        x, y = float(np.sin(2 * np.pi * f * k / fs)), float(0.9 * np.sin(2 * np.pi * f * k / fs - 0.1))
        rows.append(f"{t!r},{f},{x!r},{y!r}")
    return rows


HEADER = "time_s,excitation_hz,tau_d,tau_k"


@pytest.mark.parametrize(
    ("case", "needle"),
    [
        ("missing", "missing column(s) tau_d for --kind torque"),
        ("nonuniform", "non-uniform sampling at time_s = 1.499"),
        ("gap", "gap in the sampling after time_s = 0.099"),
        ("unordered", "time_s must increase from row to row, but goes from 0.011 s to 0.01 s at data row 12"),
        ("few", "too few periods at 5 Hz"),
        ("text", "line 7 is not numeric ('abc')"),
        ("nolog", "log file nope.csv not found"),
    ],
)
def test_identify_bad_logs_exit_2_with_one_line(tmp_path, case, needle):
    if case == "missing":
        p = _write(tmp_path, "a.csv", "time_s,excitation_hz,tau_k", [r.rsplit(",", 2)[0] + "," + r.rsplit(",", 1)[1] for r in _sine_rows()])
    elif case == "nonuniform":
        p = _write(tmp_path, "a.csv", HEADER, _sine_rows(dt_at=1500))
    elif case == "gap":
        p = _write(tmp_path, "a.csv", HEADER, _sine_rows(drop={100, 101, 102}))
    elif case == "unordered":
        rows = _sine_rows()
        rows[10], rows[11] = rows[11], rows[10]
        p = _write(tmp_path, "a.csv", HEADER, rows)
    elif case == "few":
        p = _write(tmp_path, "a.csv", HEADER, _sine_rows(n=400))
    elif case == "text":
        rows = _sine_rows()
        rows[5] = "0.005,5,abc,0.1"
        p = _write(tmp_path, "a.csv", HEADER, rows)
    else:
        p = tmp_path / "nope.csv"
    r = run("identify", "--log", p.name, "--kind", "torque", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1 and r.stdout == ""


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("simulate", "torque-id", "--controller", "pd", "--log", "no/such/dir/x.csv"), "no/such/dir does not exist"),
        (("simulate", "impact", "--controller", "lqr"), "unknown controller 'lqr'"),
        (("identify", "--log", "x.csv", "--kind", "torque", "--plot", "nowhere/p.png"), "nowhere does not exist"),
        (("export", "--controller", "pd", "--format", "c", "--out", "missing/c.h"), "missing does not exist"),
        (("export", "--controller", "pd", "--format", "c", "--gains", "bad.json"), "is not valid JSON"),
        (("export", "--controller", "pd", "--format", "c", "--gains", "wrong.json"), "unknown gain(s) ['KX'] for pd"),
        (("simulate", "impact", "--controller", "pd", "--gains", "wrong.json"), "unknown gain(s) ['KX'] for pd"),
    ],
)
def test_bad_paths_and_inputs_exit_2(tmp_path, args, needle):
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "wrong.json").write_text('{"KX": 1}')
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr, r.stderr
    folder = needle.removesuffix(" does not exist")
    flag = next((a for a, b in zip(args, args[1:]) if a.startswith("--") and b.startswith(folder + "/")), None)
    if flag is not None:  # the message names the option and the (absolute) folder
        assert f"{flag}: folder " in r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1


def test_bench_table_errors_exit_2(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text((ROOT / "problems" / "symbitron.toml").read_text() + "\n[bench]\ncoulomb = -1\n")
    r = run("simulate", "impact", "--controller", "pd", "--problem", str(p), cwd=tmp_path)
    assert r.returncode == 2 and "bench.coulomb must be non-negative" in r.stderr and "Traceback" not in r.stderr


def test_log_reader_errors_directly(tmp_path):
    p = _write(tmp_path, "r.csv", HEADER, ["0,5,1", "0.001,5,1,2"])
    with pytest.raises(LogFormatError, match="line 2 has 3 fields, the header 4"):
        read_csv(p)
    with pytest.raises(LogFormatError, match="different lengths"):
        BenchLog({"a": np.zeros(3), "b": np.zeros(4)})
    with pytest.raises(LogFormatError, match="excitation_hz is 0 everywhere"):
        from sea_tune.bench.identify import identify

        identify(BenchLog({"time_s": np.arange(10) / 1e3, "excitation_hz": np.zeros(10), "tau_d": np.zeros(10),
                           "tau_k": np.zeros(10)}), "torque")
