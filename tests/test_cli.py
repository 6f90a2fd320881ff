"""The ``sea-tune`` command line, run as a user would: in a subprocess, from another directory."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from paths import ROOT_ONLY, special_files

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path, umask: int | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sea_tune.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=120,
        preexec_fn=None if umask is None else (lambda: os.umask(umask)),
    )


def test_analyze_table(tmp_path):
    r = run("analyze", "--ideal", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for name in ("fsft", "fsfm", "cpid", "pd", "mrac", "pd-dob", "fsft-dob", "pd-af", "fsft-af"):
        assert f"\n{name} " in r.stdout
    assert "32.7259" in r.stdout  # cascaded PID bandwidth


def test_analyze_json_schema(tmp_path):
    r = run("analyze", "--ideal", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    by_name = {c["name"]: c for c in doc["controllers"]}
    assert len(by_name) == 9
    for c in doc["controllers"]:
        for key in ("gains", "bandwidth_hz", "resonance_peak_db", "passive", "min_re_z", "min_re_z_hz", "noise_rms"):
            assert key in c, (c["name"], key)
        assert {"KP", "KD"} <= set(c["gains"]) or c["name"] == "cpid"
        assert c["passive"] is True
    assert {"KP", "KD", "KC"} <= set(by_name["mrac"]["gains"])
    assert set(by_name["cpid"]["gains"]) == {"KPo", "KIo", "KDo", "KPi", "KIi"}
    for n in ("pd-dob", "fsft-dob", "pd-af", "fsft-af"):
        assert {"alpha", "filter_hz"} <= set(by_name[n]["gains"])
    assert set(by_name["fsfm"]["noise_rms"]) == {"torque", "motor_velocity"}
    assert set(by_name["pd-af"]["noise_rms"]) == {"torque", "output_acceleration"}
    # strictly proper Z: Re Z tends to 0 at infinite frequency, written as null
    assert by_name["fsft"]["min_re_z_hz"] is None


def test_analyze_selected_controllers_and_problem_file(tmp_path):
    prob = tmp_path / "p.toml"
    prob.write_text((ROOT / "problems" / "symbitron.toml").read_text().replace("bandwidth_hz = 30.0", "bandwidth_hz = 20.0"))
    r = run("analyze", "--problem", str(prob), "--controller", "pd", "fsft-dob", "--json", "--ideal", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [c["name"] for c in doc["controllers"]] == ["pd", "fsft-dob"]
    assert all(c["bandwidth_hz"] == pytest.approx(20.0, rel=1e-6) for c in doc["controllers"])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("analyze", "--controller", "lqr"), "unknown controller 'lqr'"),
        (("analyze", "--problem", "missing.toml"), "not found"),
    ],
)
def test_user_errors_exit_2_without_traceback(tmp_path, args, needle):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_bad_problem_value_exit_2(tmp_path):
    prob = tmp_path / "p.toml"
    prob.write_text((ROOT / "problems" / "symbitron.toml").read_text().replace("stiffness = 1535.0", "stiffness = -1535.0"))
    r = run("analyze", "--problem", str(prob), cwd=tmp_path)
    assert r.returncode == 2
    assert "plant.stiffness must be positive" in r.stderr and "Traceback" not in r.stderr


def test_missing_cpid_is_skipped_and_said(tmp_path):
    text = (ROOT / "problems" / "symbitron.toml").read_text()
    prob = tmp_path / "nocpid.toml"
    prob.write_text(text[: text.index("[cpid]")])
    r = run("analyze", "--problem", str(prob), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "skipped cpid" in r.stdout


def test_solve_default_summary_and_exit_0(tmp_path):
    r = run("solve", "--controller", "cpid", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "status optimal" in r.stdout
    assert "binding:" in r.stdout and "reference" in r.stdout
    assert "dB lower than the reference" in r.stdout


def test_solve_json_and_out(tmp_path):
    out = tmp_path / "res.json"
    out.write_text("an earlier result\n")
    os.chmod(out, 0o644)
    # under umask 077 a new file would be 0600: the existing file's 0644 must survive the rewrite
    # the nominal design (--robustness 0): this is about the file, not the design; the robust default is test_solve_default_summary_and_exit_0's
    r = run("solve", "--controller", "pd-dob", "--robustness", "0", "--json", "--out", str(out), cwd=tmp_path, umask=0o077)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert json.loads(out.read_text()) == doc
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    for key in ("name", "gains", "bandwidth_hz", "passive", "min_re_z", "noise_rms", "status", "objective", "solve_time_s", "binding"):
        assert key in doc
    assert doc["status"] == "optimal" and doc["passive"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res.json"]


def test_solve_infeasible_exit_1_with_conflict_in_words(tmp_path):
    """A failed solve leaves an earlier result file byte-identical; --out-always rewrites it."""
    out = tmp_path / "res.json"
    earlier = b'{"status": "optimal", "note": "an earlier good result"}\n'
    out.write_bytes(earlier)
    r = run("solve", "--controller", "fsft", "--bandwidth-hz", "300", "--robustness", "0", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 1
    assert "status infeasible" in r.stdout and "conflict" in r.stdout
    assert out.read_bytes() == earlier
    assert r.stderr.strip() == (f"sea-tune solve: {out} not written: status infeasible, and --out writes only a "
                                "certified (optimal) result; --out-always writes any")
    r = run("solve", "--controller", "fsft", "--bandwidth-hz", "300", "--robustness", "0", "--out", str(out), "--out-always", cwd=tmp_path)
    assert r.returncode == 1 and r.stderr == ""
    assert json.loads(out.read_text())["status"] == "infeasible"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res.json"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("solve", "--controller", "lqr"), "unknown controller 'lqr'"),
        (("solve", "--bandwidth-hz", "-3"), "--bandwidth-hz must be a positive number"),
        (("solve", "--bandwidth-hz", "nan"), "--bandwidth-hz must be a positive number"),
        (("solve", "--out", "/nonexistent/dir/r.json"), "folder /nonexistent/dir does not exist"),
    ],
)
def test_solve_user_errors_exit_2(tmp_path, args, needle):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("solve", "--controller", "pd", "--seed", "-1"), "tune.seed must be a non-negative integer"),
        (("solve", "--controller", "pd", "--out", "."), "is a folder"),
    ],
)
def test_solve_more_user_errors(tmp_path, args, needle):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("kind", ["fifo", "symlink", pytest.param("device", marks=ROOT_ONLY)])
def test_solve_out_special_file_exit_2_and_left_alone(tmp_path, kind):
    """``--out /dev/null`` as root once turned the device into a 0600 file; here a FIFO, a symlink to it and a copy of /dev/null."""
    path = special_files(tmp_path)[kind]
    before = os.stat(path)
    r = run("solve", "--controller", "pd", "--out", str(path), cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    assert "only regular files are written" in r.stderr and "Traceback" not in r.stderr
    after = os.stat(path)
    assert (after.st_mode, after.st_rdev, after.st_ino) == (before.st_mode, before.st_rdev, before.st_ino)
