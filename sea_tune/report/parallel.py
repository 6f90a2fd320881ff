"""Figures rendered in a second process while this one renders others: the CLI's ``--report`` on two cores.

A report's figures are drawn twice, once per format (SVG and PNG), and each
draw is pure Python holding the GIL, so a thread would not overlap them. A
forked child shares the figures as they are (no pickling of matplotlib
objects), draws one format and sends the bytes back through a pipe, while
the parent draws the other: the same files, about 0.4 s sooner when a core
is idle. Fork is used only where it is safe and pays: on POSIX, when no
other thread runs (a fork copies one thread, and a lock another thread holds
would stay held in the child: a web service or a notebook renders serially),
and when a core is idle (:func:`can_fork`). Any failure of the
child (it died, was killed, or sent nothing) makes the parent render
those figures itself; an exception in the parent (an interrupt) kills and
reaps the child as it passes.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

#: the child's figures come back within this (six PNGs take about 0.6 s), else it is killed and the caller draws them, s
RESULT_TIMEOUT_S = 60.0

__all__ = ["Forked", "can_fork"]


def can_fork() -> bool:
    """Whether :class:`Forked` runs a child here: POSIX ``fork``, this is the only thread, and a core is idle.

    Idle: the last minute's load average leaves at least half a core beside
    this process. On a busy machine a second process only competes with the
    first (the scheduler shares the CPU between sessions, not processes), so
    the figures are drawn in turn, as fast as the machine allows.
    """
    if not hasattr(os, "fork") or threading.active_count() != 1:
        return False
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return cores >= 2 and os.getloadavg()[0] <= cores - 0.5  # the load counts this process too


class Forked:
    """``render(item)`` for each of ``items``, in a forked child; :meth:`result` collects the bytes, by key.

    Use as a context manager: leaving the block kills the child if it still
    runs (an exception in the parent) and always reaps it.
    """

    def __init__(self, items: Sequence[tuple[str, Any]], render: Callable[[Any], bytes]) -> None:
        self.pid: int | None = None
        self._fd: int | None = None
        if not items or not can_fork():
            return
        read, write = os.pipe()
        try:
            pid = os.fork()
        except OSError:  # no process to spare: the caller draws them itself
            os.close(read)
            os.close(write)
            return
        if pid == 0:  # the child: draw, send, and leave at once (no exit handlers, no flushing of the parent's buffers)
            code = 1
            try:
                for s in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(s, signal.SIG_DFL)  # a Ctrl-C to the process group ends the child too
                os.close(read)
                data = pickle.dumps({key: render(item) for key, item in items}, protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(write, "wb") as fh:
                    fh.write(data)
                code = 0
            finally:
                os._exit(code)
        os.close(write)
        self.pid, self._fd = pid, read

    def result(self) -> dict[str, bytes]:
        """The child's bytes by key; ``{}`` if there is no child or it failed (the caller renders them itself)."""
        if self._fd is None:
            return {}
        fd, self._fd = self._fd, None
        chunks, deadline = [], time.monotonic() + RESULT_TIMEOUT_S
        with os.fdopen(fd, "rb", buffering=0) as fh:
            while True:  # to the child's end of file, or the deadline: a child stuck on a lock must not hang us
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([fh], [], [], left)[0]:
                    self._reap(kill=True)
                    return {}
                chunk = fh.read(1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
        data = b"".join(chunks)
        if self._reap() != 0:
            return {}
        try:
            got = pickle.loads(data)  # from our own child, through our own pipe
        except (pickle.UnpicklingError, EOFError, ValueError):
            return {}
        return got if isinstance(got, dict) else {}

    def _reap(self, kill: bool = False) -> int | None:
        """Wait for the child (killed first with ``kill``); its exit status, or None if there was none."""
        if self.pid is None:
            return None
        if kill:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(self.pid, 0)  # an interrupt here leaves pid set: __exit__ kills and reaps it
        self.pid = None
        return os.waitstatus_to_exitcode(status)

    def __enter__(self) -> Forked:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self._reap(kill=True)
