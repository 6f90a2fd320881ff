"""Ctrl-C (SIGINT) and SIGTERM stop ``sea-tune solve`` within a second, cleanly, in any phase of the solve.

Each case runs the command in a subprocess, as a user would, with both
signals at their defaults (as an interactive shell leaves them: a
background job of a script would start with SIGINT ignored), sends the
signal and asserts: the process ends within 1 s of it with 130 (SIGINT) or
143 (SIGTERM), stderr is one line and no traceback, and an existing
``--out`` file is byte-identical (or no file appears).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from paths import listing
from procs import children_of, running

ROOT = Path(__file__).resolve().parents[1]
SLOW = ROOT / "tests" / "slow_solver.py"
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
EARLIER = b'{"status": "optimal", "note": "an earlier result"}\n'


def default_signals() -> None:
    for s in CODES:
        signal.signal(s, signal.SIG_DFL)


def slow_problem(folder: Path) -> Path:
    """The default problem with 16 starts: the cpid solve lasts a few seconds."""
    p = folder / "slow.toml"
    p.write_text((ROOT / "problems" / "symbitron.toml").read_text() + "\n[tune]\nmultistart = 16\n")
    return p


def interrupt(cmd: list[str], cwd: Path, sig: int, *, after_s: float = 0.3, when=None,
              env: dict[str, str] | None = None) -> tuple[subprocess.CompletedProcess, float]:
    """Start ``cmd``, send ``sig`` ``after_s`` after the start (or after ``when(pid)`` turns true), wait.

    Returns the finished process and the seconds from the signal to its end.
    """
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=default_signals, env=env)
    try:
        t0 = time.monotonic()
        while when is not None and not when(p.pid):
            assert p.poll() is None, f"ended before the signal: {p.communicate()}"
            assert time.monotonic() - t0 < 60, "the awaited phase never came"
            time.sleep(0.01)
        time.sleep(after_s)
        assert p.poll() is None, f"ended before the signal: {p.communicate()}"
        p.send_signal(sig)
        ts = time.monotonic()
        out, err = p.communicate(timeout=30)
        took = time.monotonic() - ts
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    return subprocess.CompletedProcess(cmd, p.returncode, out, err), took


def check_stopped(r: subprocess.CompletedProcess, took: float, sig: int) -> None:
    name = signal.Signals(sig).name
    assert took < 1.0, f"{took:.2f} s from {name} to exit"
    assert r.returncode == CODES[sig], (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "FATAL" not in r.stderr
    assert r.stderr.splitlines() == [f"sea-tune solve: interrupted by {name}; stopped without writing any file"]


@pytest.mark.parametrize("existing", [False, True], ids=["no-out-file", "existing-out-file"])
@pytest.mark.parametrize("sig", list(CODES), ids=lambda s: signal.Signals(s).name)
def test_signal_0_3_s_into_solve(tmp_path, sig, existing):
    out = tmp_path / "r.json"
    if existing:
        out.write_bytes(EARLIER)
    prob = slow_problem(tmp_path)
    cmd = [sys.executable, "-m", "sea_tune.cli", "solve", "--problem", str(prob), "--out", str(out)]
    r, took = interrupt(cmd, tmp_path, sig)
    check_stopped(r, took, sig)
    assert r.stdout == ""
    assert (out.read_bytes() == EARLIER) if existing else not out.exists()
    assert listing(tmp_path) == sorted(["slow.toml"] + (["r.json"] if existing else []))


@pytest.mark.skipif(not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2,
                    reason="forks on Linux with two cores only")
@pytest.mark.parametrize("sig", list(CODES), ids=lambda s: signal.Signals(s).name)
def test_a_signal_to_a_solve_with_a_forked_child_ends_both(tmp_path, sig):
    """The starts shared with a forked child (sea_tune._fork): the signal goes to the command only, as a
    supervisor's would; the command stops as always, and its child dies with it (none is left solving)."""
    prob = slow_problem(tmp_path)
    cmd = [sys.executable, "-m", "sea_tune.cli", "solve", "--problem", str(prob)]
    kids: list[int] = []

    def forked(pid: int) -> bool:
        kids[:] = children_of(pid)
        return bool(kids)

    r, took = interrupt(cmd, tmp_path, sig, after_s=0.0, when=forked, env=dict(os.environ, SEA_TUNE_FORK="force"))
    check_stopped(r, took, sig)
    deadline = time.monotonic() + 5
    while any(running(k) for k in kids):
        assert time.monotonic() < deadline, f"the forked child {kids} outlived the command"
        time.sleep(0.02)



def test_sigint_inside_ipopt(tmp_path):
    """CasADi's IPOPT swallows a KeyboardInterrupt raised inside it; ours is raised elsewhere."""
    marker, out = tmp_path / "marker", tmp_path / "r.json"
    out.write_bytes(EARLIER)
    cmd = [sys.executable, str(SLOW), "ipopt", str(marker), "solve", "--controller", "cpid", "--out", str(out), "--json"]
    r, took = interrupt(cmd, tmp_path, signal.SIGINT, after_s=0.2, when=lambda _: marker.exists())
    check_stopped(r, took, signal.SIGINT)
    assert marker.read_text().splitlines()[-1] == "iteration"  # ended inside an IPOPT call
    assert r.stdout.strip() == ('{"status": "interrupted", "message": "interrupted by SIGINT; stopped without '
                                'writing any file", "signal": "SIGINT"}')
    assert out.read_bytes() == EARLIER


def test_sigterm_inside_clarabel(tmp_path):
    """Clarabel does not poll for signals at all; the handler runs in the main thread meanwhile."""
    marker, out = tmp_path / "marker", tmp_path / "r.json"
    out.write_bytes(EARLIER)
    cmd = [sys.executable, str(SLOW), "clarabel", str(marker),
           "solve", "--controller", "pd-dob", "--method", "convex", "--ideal", "--out", str(out)]
    r, took = interrupt(cmd, tmp_path, signal.SIGTERM, after_s=0.4, when=lambda _: marker.exists())
    check_stopped(r, took, signal.SIGTERM)
    assert marker.read_text().splitlines() == ["enter"]  # ended inside the Clarabel call
    assert out.read_bytes() == EARLIER


def test_handlers_respect_an_ignored_signal_and_are_restored():
    from sea_tune.cli._signals import signals_handled

    before = {s: signal.getsignal(s) for s in CODES}
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as for a background job of a non-interactive shell
    try:
        with signals_handled():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN, before[signal.SIGTERM])
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) == before[signal.SIGTERM]
    finally:
        for s, h in before.items():
            signal.signal(s, h)


def test_worker_result_and_errors_reach_the_caller():
    from sea_tune.cli._signals import run_interruptibly
    from sea_tune.errors import ParameterError

    assert run_interruptibly(lambda a, b=0: a + b, 2, b=3) == 5

    def bad():
        raise ParameterError("tune.free is empty")
    with pytest.raises(ParameterError, match="tune.free is empty"):
        run_interruptibly(bad)


# ------------------------------------------------------------------ issue 17, item 16: start-up and pools


def test_the_console_module_loads_almost_nothing_before_its_handlers():
    """The console script imports ``sea_tune.cli.main`` before it can install a handler: keep that import tiny."""
    code = ("import sys; before = set(sys.modules); import sea_tune.cli.main; "
            "print(' '.join(sorted(set(sys.modules) - before)))")
    new = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    heavy = {"argparse", "json", "threading", "typing", "inspect", "numpy", "sea_tune.errors", "sea_tune.cli.solve"}
    assert not heavy & set(new), sorted(heavy & set(new))
    # which small stdlib modules are new depends on what site loaded first (an editable install's finder loads
    # collections and functools; a plain install does not): the test is that nothing else is
    ours = [m for m in new if m.split(".")[0] not in sys.stdlib_module_names]
    assert all(m.startswith("sea_tune") for m in ours), ours
    assert len([m for m in new if not m.startswith("sea_tune")]) <= 24, new  # 18 with a plain install (signal, enum, ...)


def _interpreter_start_s() -> float:
    """Wall time of a bare ``python -c pass`` (the best of 3): before it, no program can have handlers in."""
    best = math.inf
    for _ in range(3):
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        best = min(best, time.monotonic() - t0)
    return best


def _startup_outcome(cmd: list[str], sig: int, ms: int, floor_ms: float) -> str | None:
    """Send ``sig`` ``ms`` after spawning ``cmd``; None if the promise holds, else what broke it."""
    p = subprocess.Popen([*cmd, "solve", "--controller", "cpid"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=default_signals)
    time.sleep(ms / 1000)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    lines = err.strip().splitlines()
    if p.returncode in (CODES[sig], 0, 1) and "Traceback" not in err and len(lines) <= 1:
        return None
    # the interpreter's own start-up (site, .pth files) and the imports that run before console() can
    # install a handler (module bodies, "in <module>"): no program can help those; a frame of a function
    # of ours means a handler should have been there
    ours = [ln for ln in lines if ln.strip().startswith(f'File "{ROOT / "sea_tune"}')]
    if "Traceback" in err and all(ln.rstrip().endswith("in <module>") for ln in ours):
        return None
    if p.returncode == -sig and not err and ms < floor_ms:
        return None
    return f"{signal.Signals(sig).name} at {ms} ms: exit {p.returncode}, {len(lines)} line(s): {lines[-1:]}"


def _startup_outcomes(delays_ms: list[int], runs: int) -> list[str]:
    """Send each signal ``delays_ms`` after spawning the console script; the outcomes that break the promise.

    A silent death by the signal is the interpreter's start-up, before any handler can exist, when it comes
    within 1.5x a bare interpreter's start (+10 ms). That floor is measured on the machine's load of the
    moment: a silent death past the floor measured at the start is measured again, and the same spawn is
    repeated once under the new floor. A handler installed late fails both times; a load spike of a shared
    machine (a fresh clone's CI ran into one at 40 ms) does not.
    """
    script = Path(sys.executable).with_name("sea-tune")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "sea_tune.cli"]
    floor_ms = 1000 * 1.5 * _interpreter_start_s() + 10
    bad = []
    for sig in CODES:
        for ms in delays_ms:
            for _ in range(runs):
                what = _startup_outcome(cmd, sig, ms, floor_ms)
                if what is not None and "exit -" in what and ", 0 line(s)" in what:
                    now_ms = 1000 * 1.5 * _interpreter_start_s() + 10
                    again = _startup_outcome(cmd, sig, ms, max(floor_ms, now_ms))
                    what = None if again is None else f"{what}; again (floor {now_ms:.0f} ms): {again}"
                if what is not None:
                    bad.append(what)
    return bad


def test_a_signal_during_start_up_is_an_interrupt():
    assert _startup_outcomes(list(range(0, 101, 20)), runs=1) == []


def test_a_signal_during_start_up_is_an_interrupt_every_10_ms():
    assert _startup_outcomes(list(range(0, 101, 10)), runs=3) == []


def test_interrupting_a_process_pool_prints_one_line(tmp_path):
    """The resource tracker's "leaked semaphore objects" warning (two lines) no longer follows the interrupt."""
    cmd = [sys.executable, "-m", "sea_tune.cli", "pareto", "--controller", "pd", "--points", "6", "--workers", "2"]
    r, took = interrupt(cmd, tmp_path, signal.SIGINT, after_s=5.0)
    assert r.returncode == 130, r.stderr
    assert r.stderr.splitlines() == ["sea-tune pareto: interrupted by SIGINT; stopped without writing any file"]
