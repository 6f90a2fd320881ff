"""``sea-tune solve --out``: which files are written, with which mode, and what a failure leaves.

Most cases call :func:`sea_tune.cli.main.main` in-process with a canned
result in place of the solve (the rules are about files, not about tuning);
``test_cli.py`` runs the real thing in subprocesses.
"""

from __future__ import annotations

import errno
import json
import os
import stat
from dataclasses import replace

import pytest
from paths import ROOT_ONLY, listing, special_files

import sea_tune.tuning.solve as tuning_solve
from sea_tune.cli.main import main
from sea_tune.status import Status


@pytest.fixture(scope="module")
def optimal():
    res = tuning_solve.solve(None, "pd")
    assert res.status == Status.OPTIMAL
    return res


@pytest.fixture
def canned(monkeypatch, optimal):
    """Make ``sea-tune solve`` return a given result; call it with the status wanted."""
    def use(status: Status = Status.OPTIMAL):
        res = optimal if status == Status.OPTIMAL else replace(optimal, status=status, message=f"{status} for the test")
        monkeypatch.setattr(tuning_solve, "solve", lambda *a, **k: res)
        return res
    return use


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_new_out_file_gets_the_umask_mode(tmp_path, capsys, canned, umask):
    canned()
    umask(0o022)
    code, _, err = cli(capsys, "solve", "--controller", "pd", "--out", str(tmp_path / "r.json"))
    assert code == 0, err
    assert stat.S_IMODE(os.stat(tmp_path / "r.json").st_mode) == 0o644
    assert listing(tmp_path) == ["r.json"]


def test_out_through_a_symlink_replaces_its_target(tmp_path, capsys, canned):
    res = canned()
    (tmp_path / "a.json").write_text("old\n")
    (tmp_path / "latest.json").symlink_to("a.json")
    code, _, err = cli(capsys, "solve", "--controller", "pd", "--out", str(tmp_path / "latest.json"))
    assert code == 0, err
    assert (tmp_path / "latest.json").is_symlink()
    assert json.loads((tmp_path / "a.json").read_text()) == res.to_dict()


@pytest.mark.parametrize("status", [s for s in Status if s != Status.OPTIMAL])
def test_failed_solve_leaves_out_file_untouched(tmp_path, capsys, canned, status):
    canned(status)
    p = tmp_path / "r.json"
    p.write_bytes(b'{"status": "optimal", "earlier": true}\n')
    before = p.read_bytes(), os.stat(p).st_mtime_ns
    code, out, err = cli(capsys, "solve", "--controller", "pd", "--out", str(p))
    assert code == 1
    assert (p.read_bytes(), os.stat(p).st_mtime_ns) == before
    assert f"not written: status {status}" in err and "--out-always" in err
    assert len(err.strip().splitlines()) == 1
    # no new file either
    code, _, _ = cli(capsys, "solve", "--controller", "pd", "--out", str(tmp_path / "new.json"))
    assert code == 1 and listing(tmp_path) == ["r.json"]
    # --out-always writes it
    code, _, err = cli(capsys, "solve", "--controller", "pd", "--out", str(p), "--out-always")
    assert code == 1 and json.loads(p.read_text())["status"] == status


def test_out_always_needs_out(capsys, canned):
    canned()
    code, _, err = cli(capsys, "solve", "--out-always")
    assert code == 2 and "--out-always needs --out FILE" in err


@pytest.mark.parametrize("kind", ["fifo", "socket", "symlink", pytest.param("device", marks=ROOT_ONLY)])
def test_special_out_paths_exit_2_before_the_solve(tmp_path, capsys, monkeypatch, kind):
    def no_solve(*a, **k):
        raise AssertionError("the solve ran although --out was refused")
    monkeypatch.setattr(tuning_solve, "solve", no_solve)
    path = special_files(tmp_path)[kind]
    mode = os.stat(path).st_mode
    code, out, err = cli(capsys, "solve", "--out", str(path))
    assert code == 2 and out == ""
    assert err.startswith("sea-tune solve: error: --out: ") and "only regular files are written" in err
    assert len(err.strip().splitlines()) == 1
    assert os.stat(path).st_mode == mode  # still the FIFO, socket or device it was


def test_out_that_becomes_special_during_the_solve(tmp_path, capsys, monkeypatch, optimal):
    """Checked before the solve and again at write time."""
    p = tmp_path / "r.json"

    def solve_then_swap(*a, **k):
        os.mkfifo(p)
        return optimal
    monkeypatch.setattr(tuning_solve, "solve", solve_then_swap)
    code, _, err = cli(capsys, "solve", "--controller", "pd", "--out", str(p))
    assert code == 2 and "is a FIFO" in err and stat.S_ISFIFO(os.stat(p).st_mode)


@pytest.mark.parametrize("flag", [(), ("--json",)])
def test_full_disk_is_exit_2_with_path_and_reason(tmp_path, capsys, monkeypatch, canned, flag):
    canned()
    p = tmp_path / "r.json"
    p.write_text("old\n")
    real = os.fsync

    def full(fd):
        if fd > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)
    monkeypatch.setattr(os, "fsync", full)
    code, out, err = cli(capsys, "solve", "--controller", "pd", "--out", str(p), *flag)
    assert code == 2
    assert err.strip() == f"sea-tune solve: error: --out: cannot write {p}: No space left on device (ENOSPC); this file was not written (an old one is unchanged)"
    assert p.read_text() == "old\n" and listing(tmp_path) == ["r.json"]


# ------------------------------------------------------------ --json: one object for every outcome

def low_bandwidth_problem(folder) -> str:
    """The shipped problem at 0.05 Hz, which PD's analytic rule cannot meet (an UnattainableTargetError)."""
    from test_bad_input import BASE, edit

    p = folder / "low.toml"
    p.write_text(edit(BASE, "target", "bandwidth_hz", "0.05"))
    return str(p)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["analyze", "--controller", "pd", "--problem", "LOW"], "cannot be met by PD"),
        (["solve", "--controller", "pd", "--problem", "LOW"], "cannot be met by PD"),
        (["analyze", "--controller", "lqr"], "unknown controller 'lqr'"),
        (["solve", "--method", "magic"], "argument --method: invalid choice: 'magic'"),
        (["solve", "--bandwidth-hz", "fast"], "argument --bandwidth-hz: invalid float value: 'fast'"),
        (["solve", "--bandwidth-hz", "1e7"], "--bandwidth-hz = 1e+07 is above the supported frequency range"),
        (["solve", "--out", "/nonexistent/dir/r.json"], "folder /nonexistent/dir does not exist"),
    ],
)
def test_json_error_object_for_user_errors(tmp_path, capsys, argv, needle):
    argv = [low_bandwidth_problem(tmp_path) if a == "LOW" else a for a in argv]
    code, out, err = cli(capsys, *argv, "--json")
    assert code == 2
    doc = json.loads(out)
    assert doc["status"] == "error" and needle in doc["message"]
    assert err.splitlines()[-1] == f"sea-tune {argv[0]}: error: {doc['message']}"
    assert "Traceback" not in err


def test_json_flag_abbreviated_still_gives_json(capsys):
    code, out, _ = cli(capsys, "solve", "--method", "magic", "--js")
    assert code == 2 and json.loads(out)["status"] == "error"
