"""Work shared with a forked child (``sea_tune._fork``): the tuner's starts on two cores, the same answer as serially."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import pytest
from procs import children_of, gone

import sea_tune as st
from sea_tune import _fork
from sea_tune.cli._signals import run_interruptibly

posix = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks on Linux only")


def _claimed(marker) -> None:
    """In the parent's first task: wait until the child has taken a task of its own (it wrote ``marker``)."""
    t0 = time.monotonic()
    while not marker.exists():
        assert time.monotonic() - t0 < 10, "the child never took a task"
        time.sleep(0.005)


@posix
def test_both_processes_take_tasks_and_the_list_is_whole_and_in_order(forking):
    parent = os.getpid()

    def task(i: int) -> tuple[int, int]:
        time.sleep(0.05)
        return i * i, os.getpid()

    out = _fork.fork_map(task, 8)
    assert [v for v, _ in out] == [i * i for i in range(8)]
    pids = {p for _, p in out}
    assert parent in pids and len(pids) == 2  # the child did some of them
    assert gone(next(p for p in pids if p != parent))


@posix
def test_what_a_dead_child_did_not_deliver_is_done_here(forking, tmp_path):
    parent, marker = os.getpid(), tmp_path / "claimed"

    def task(i: int) -> int:
        if os.getpid() != parent:
            marker.touch()
            os._exit(3)  # the child dies at its first task, which this process must then do itself
        if i == 0:
            _claimed(marker)
        return -i

    assert _fork.fork_map(task, 6) == [0, -1, -2, -3, -4, -5]


@posix
def test_a_stuck_child_is_killed_at_the_deadline(forking, monkeypatch, tmp_path):
    parent, marker = os.getpid(), tmp_path / "claimed"
    monkeypatch.setattr(_fork, "CHILD_GRACE_S", 0.3)

    def task(i: int) -> int:
        if os.getpid() != parent:
            marker.touch()
            threading.Event().wait(60)
        if i == 0:
            _claimed(marker)
        return i

    t0 = time.monotonic()
    assert _fork.fork_map(task, 4) == [0, 1, 2, 3]
    assert time.monotonic() - t0 < 5.0


@posix
def test_an_error_here_propagates_and_the_child_is_reaped(forking, tmp_path):
    parent, marker = os.getpid(), tmp_path / "claimed"

    def task(i: int) -> int:
        if os.getpid() == parent:
            _claimed(marker)
            raise ValueError("boom")
        marker.touch()
        threading.Event().wait(60)
        return i

    children_before = set(children_of(os.getpid()))
    with pytest.raises(ValueError, match="boom"):
        _fork.fork_map(task, 4)
    assert set(children_of(os.getpid())) <= children_before


def test_no_fork_beside_an_undeclared_thread_when_disabled_or_on_a_busy_machine(forking, monkeypatch):
    assert _fork.can_fork()
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not _fork.can_fork()
        assert _fork.fork_map(lambda i: os.getpid(), 3) == [os.getpid()] * 3  # serially, here
    finally:
        stop.set()
        t.join()
    monkeypatch.setenv("SEA_TUNE_FORK", "0")
    assert not _fork.can_fork()
    monkeypatch.delenv("SEA_TUNE_FORK")
    monkeypatch.setattr(_fork, "_DISABLED", True)
    assert not _fork.can_fork()
    monkeypatch.setattr(_fork, "_DISABLED", False)
    busy = 10.0 * len(os.sched_getaffinity(0))
    monkeypatch.setattr(os, "getloadavg", lambda: (busy, busy, busy))
    assert not _fork.can_fork()
    monkeypatch.setattr(os, "getloadavg", lambda: (_ for _ in ()).throw(OSError("no load average")))
    assert not _fork.can_fork()  # and no error


@posix
def test_the_cli_worker_forks_because_the_main_thread_only_waits(forking):
    # run_interruptibly declares the calling thread as waiting while its worker runs: the worker forks, from a
    # thread that is not the main one, and both processes deliver
    def task(i: int) -> int:
        time.sleep(0.05)
        return os.getpid()

    assert len(set(run_interruptibly(_fork.fork_map, task, 8))) == 2
    assert _fork.can_fork()  # and takes the declaration back


@posix
def test_a_solve_on_two_cores_is_the_serial_solve(forking, monkeypatch):
    prob = st.default_problem().ideal()
    forks: list[int] = []
    real_fork = os.fork

    def counted() -> int:
        pid = real_fork()
        if pid:
            forks.append(pid)
        return pid

    monkeypatch.setattr(os, "fork", counted)
    delivered: list[int] = []
    real_result = _fork.Child.result

    def counted_result(self, timeout_s):
        got = real_result(self, timeout_s)
        delivered.append(len(got))
        return got

    monkeypatch.setattr(_fork.Child, "result", counted_result)
    two = st.solve(prob, "cpid")
    monkeypatch.setenv("SEA_TUNE_FORK", "0")
    n = len(forks)
    one = st.solve(prob, "cpid")
    assert len(forks) == n  # the second ran here only
    assert two.status == one.status == "optimal"
    assert two.gains == one.gains and two.objective == one.objective and two.checks == one.checks  # to the bit
    keys = ("iterations", "restored", "converged", "distinct_optima", "trajectories", "certified")
    assert {k: two.solver.get(k) for k in keys} == {k: one.solver.get(k) for k in keys}
    assert [r["return_status"] for r in two.solver["rounds"]] == [r["return_status"] for r in one.solver["rounds"]]
    assert forks and delivered and all(delivered)  # the first solve's starts were shared, and the children delivered


@posix
def test_the_child_ends_on_a_signal_unless_the_parent_ignores_it(forking):
    parent = os.getpid()
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers are set in the main thread only")

    def disposition(i: int) -> tuple[bool, object]:
        time.sleep(0.05)
        return os.getpid() != parent, signal.getsignal(signal.SIGINT)

    old = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, lambda *a: None)  # the CLI's handler: the child ends on Ctrl-C instead
        got = _fork.fork_map(disposition, 4)
        assert {d for child, d in got if child} == {signal.SIG_DFL}
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a service's job process: SIGINT is its server's
        got = _fork.fork_map(disposition, 4)
        assert {d for child, d in got if child} == {signal.SIG_IGN}
    finally:
        signal.signal(signal.SIGINT, old)
