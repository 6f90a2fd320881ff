"""Defects the re-run of the audit (benchmarks/audit.py) still found after the issue-17 fixes, each closed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, cwd, env=None, stdout=subprocess.PIPE):
    return subprocess.run([sys.executable, "-m", "sea_tune.cli", *args], cwd=cwd, stdout=stdout, stderr=subprocess.PIPE,
                          text=True, env={**os.environ, **(env or {})}, timeout=120)


def test_a_key_given_twice_in_a_gains_file_is_an_error(tmp_path):
    (tmp_path / "g.json").write_text('{"KP": 3.0, "KD": 0.1, "KP": -5.0}')
    r = _cli("export", "--controller", "pd", "--format", "json", "--gains", "g.json", cwd=tmp_path)
    assert r.returncode == 2 and "'KP' is given twice" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_the_error_line_survives_a_closed_stdout(tmp_path):
    r = subprocess.run(f"{sys.executable} -m sea_tune.cli analyze --bogus --json | true", shell=True, cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert "error: unrecognized arguments: --bogus" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_a_name_the_terminal_cannot_encode_is_escaped(tmp_path):
    text = (ROOT / "sea_tune" / "problems" / "symbitron.toml").read_text()
    name = next(line for line in text.splitlines() if line.startswith("name"))
    (tmp_path / "p.toml").write_text(text.replace(name, 'name = "Symbitron \u00e9t\u00e9"'))
    r = _cli("analyze", "--ideal", "--controller", "pd", "--problem", "p.toml", cwd=tmp_path, env={"PYTHONIOENCODING": "ascii"})
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "\\xe9" in r.stdout


def test_identify_bounds_the_torque_limit(tmp_path):
    r = _cli("identify", "--log", "x.csv", "--kind", "torque", "--torque-limit", "1e308", cwd=tmp_path)
    assert r.returncode == 2 and "--torque-limit" in r.stderr and "bench_torque" in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1
