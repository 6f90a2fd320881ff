"""The report's figures drawn in a forked child (``--report`` on two cores): the same files, and no child left behind."""

from __future__ import annotations

import os
import threading
import time

import pytest
from procs import gone

import sea_tune as st
from sea_tune.report import document, parallel
from sea_tune.report.assemble import build_report
from sea_tune.report.parallel import Forked

pytest.importorskip("matplotlib")
posix = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


@posix
def test_a_child_renders_and_is_reaped(forking):
    with Forked([("a", 1), ("b", 200)], lambda x: bytes([x]) * 3) as child:
        pid = child.pid
        assert pid is not None
        assert child.result() == {"a": b"\x01\x01\x01", "b": b"\xc8\xc8\xc8"}
    assert gone(pid)


@posix
def test_a_failing_child_gives_nothing_and_an_interrupted_parent_kills_it(forking):
    with Forked([("a", 1)], lambda x: 1 / 0) as child:
        assert child.result() == {}  # the caller renders these itself
    with pytest.raises(KeyboardInterrupt):
        with Forked([("a", 1)], lambda x: threading.Event().wait(60) or b"") as child:
            pid = child.pid
            raise KeyboardInterrupt
    assert gone(pid)


def test_no_fork_with_another_thread_or_on_a_busy_machine(monkeypatch):
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not parallel.can_fork()
        with Forked([("a", 1)], lambda x: b"x") as child:
            assert child.pid is None and child.result() == {}
    finally:
        stop.set()
        t.join()
    monkeypatch.setattr(os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    assert not parallel.can_fork()


@posix
def test_the_parallel_report_is_the_serial_one_byte_for_byte(forking, monkeypatch):
    prob = st.default_problem()
    res = st.analyze(prob, ["pd", "fsft-dob"])
    serial = build_report(res, prob).files()
    drawn = []  # in this process; the child's own list is the child's
    render = document._render
    monkeypatch.setattr(document, "_render", lambda fig, fmt: drawn.append(fmt) or render(fig, fmt))
    rep = build_report(res, prob)
    both = rep.files(parallel=True)
    assert drawn and set(drawn) == {"svg"}  # the PNGs came from the child
    assert list(both) == list(serial)
    assert all(both[k] == serial[k] for k in serial)
    assert rep.png("bode") is both["bode.png"]  # kept: asked again, not drawn again


@posix
def test_a_child_stuck_past_the_deadline_is_killed_and_gives_nothing(forking, monkeypatch):
    monkeypatch.setattr(parallel, "RESULT_TIMEOUT_S", 0.5)
    t0 = time.monotonic()
    with Forked([("a", 1)], lambda x: threading.Event().wait(60) or b"") as child:
        pid = child.pid
        assert child.result() == {}
    assert time.monotonic() - t0 < 5.0 and gone(pid)
