"""The service's workers: each job in a process of its own, on a local pool of N slots.

A dispatcher thread takes the oldest queued job from the store whenever a slot
is free and starts a process for it (forked from a fork server that has the
library loaded, so that a job starts in milliseconds and never inherits a lock
held by one of the server's threads). The process runs the job through
:func:`.jobs.run_job` and sends its progress and its result back on a pipe;
the dispatcher writes them to the store. Cancelling a job terminates its
process (SIGTERM, then SIGKILL after :data:`KILL_AFTER_S`), well within a
second. With a Dask scheduler, a job's process runs the points of a front or
of a robustness study on the cluster, on the executors that fronts use.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from .storage import Store

#: seconds between the SIGTERM of a cancelled job's process and its SIGKILL
KILL_AFTER_S = 0.3
#: the dispatcher's longest sleep, s: how soon it sees a new job or a cancel
TICK_S = 0.05
#: a job's process runs this much nicer than the server, so that the API answers promptly while jobs take the cores
JOB_NICENESS = 10
#: at most this many progress messages a second from a job
PROGRESS_HZ = 5.0


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when its parent (the fork server) ends, as it does when the server is killed."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: an orphan finishes its job and its result is dropped
        pass


def _child(conn: Connection, kind: str, text: str, options: dict[str, Any], scheduler: str | None) -> None:
    """A job's process: run it, send ``("progress", f)`` messages, then ``("done", text)`` or ``("failed", message)``."""
    _die_with_parent()
    os.nice(JOB_NICENESS)
    from .._fork import disable

    disable()  # the pool's other jobs take the other cores: no forked starts on top of them
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle: it re-queues this job
    from ..errors import SeaTuneError
    from .jobs import run_job

    last = [0.0]

    def progress(done: float, total: float = 1.0) -> None:
        now = time.monotonic()
        if now - last[0] >= 1.0 / PROGRESS_HZ:
            last[0] = now
            conn.send(("progress", min(1.0, done / total) if total else 1.0))

    try:
        conn.send(("done", run_job(kind, text, options, progress, scheduler)))
    except SeaTuneError as exc:
        conn.send(("failed", " ".join(str(exc).splitlines())))
    except Exception as exc:  # noqa: BLE001 - a bug is a failed job with its one line, never a dead server
        conn.send(("failed", f"internal error: {type(exc).__name__}: {' '.join(str(exc).splitlines())}"))
    conn.close()


def context() -> Any:
    """The multiprocessing context of the job processes: a fork server with the library loaded."""
    from .jobs import PRELOAD

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


#: a job still running after this long is stopped and fails, s (``sea-tune serve --job-timeout``)
JOB_TIMEOUT_S = 3600.0


@dataclass
class _Running:
    proc: Any
    conn: Connection
    ended: bool = False
    started: float = 0.0


class Pool:
    """Run the store's queued jobs on ``workers`` processes at a time.

    Parameters
    ----------
    store : Store
    workers : int
        Jobs running at once.
    scheduler : str, optional
        A Dask scheduler's address, for the points of fronts and robustness studies.
    """

    def __init__(self, store: Store, workers: int, scheduler: str | None = None, job_timeout_s: float = JOB_TIMEOUT_S) -> None:
        self.store, self.workers, self.scheduler, self.job_timeout_s = store, workers, scheduler, job_timeout_s
        self._ctx = self.context = context()
        self._running: dict[int, _Running] = {}
        self._cancel: set[int] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)  # a full pipe already says "look": a wake never blocks the API
        self._thread = threading.Thread(target=self._loop, name="sea-tune-dispatcher", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def wake(self) -> None:
        """A new job is queued: look now rather than at the next tick."""
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def cancel(self, jid: int) -> None:
        """Stop a job's process if it runs here (the store already says ``cancelled``)."""
        with self._lock:
            self._cancel.add(jid)
        self.wake()

    def stop(self) -> list[int]:
        """End the dispatcher and every job process; their jobs go back to ``queued``. Returns their ids."""
        self._stop.set()
        self.wake()
        self._thread.join(timeout=2.0)
        ids = list(self._running)
        for r in self._running.values():
            _terminate(r.proc)
        self.store.requeue(ids)
        self._running.clear()
        return ids

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._round()
            except Exception as exc:  # noqa: BLE001 - a locked database or a failed fork must not end the queue
                print(f"sea-tune serve: dispatcher: {type(exc).__name__}: {exc}; retrying", file=sys.stderr, flush=True)
                self._stop.wait(TICK_S)

    def _round(self) -> None:
        """Collect what ended, stop what was cancelled, start queued jobs into free slots, then wait a tick."""
        self._collect()
        self._kill_cancelled()
        self._kill_overdue()
        while len(self._running) < self.workers and not self._stop.is_set():
            job = self.store.claim()
            if job is None:
                break
            try:
                self._start(job)
            except Exception as exc:  # claimed but not started: it fails with the reason, not left 'running'
                self.store.finish(job["id"], "failed", message=f"the job's process could not start: {type(exc).__name__}: {exc}")
                raise
        waitables = [self._wake_r] + [r.conn for r in self._running.values()] + [r.proc.sentinel for r in self._running.values()]
        for w in wait(waitables, timeout=TICK_S):
            if w == self._wake_r:
                os.read(self._wake_r, 4096)

    def _start(self, job: dict[str, Any]) -> None:
        mine, theirs = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_child, args=(theirs, job["kind"], job["problem_text"], job["options"],
                                                      self.scheduler), name=f"sea-tune-job-{job['id']}", daemon=True)
        proc.start()
        theirs.close()
        self._running[job["id"]] = _Running(proc, mine, started=time.monotonic())

    def _drain(self, jid: int, r: _Running) -> None:
        """Store what job ``jid``'s process has sent: progress, and its result or failure."""
        try:
            while r.conn.poll():
                what, value = r.conn.recv()
                if what == "progress":
                    self.store.progress(jid, float(value))
                else:
                    self.store.finish(jid, what, result=value if what == "done" else None,
                                      message=None if what == "done" else value)
                    r.ended = True
        except (EOFError, OSError):
            pass

    def _collect(self) -> None:
        for jid, r in list(self._running.items()):
            self._drain(jid, r)
            if not r.proc.is_alive():
                r.proc.join()
                self._drain(jid, r)  # it may have sent its result and ended since the first look
                if not r.ended:
                    self.store.finish(jid, "failed", message=f"the job's process ended with exit code {r.proc.exitcode}")
                r.conn.close()
                del self._running[jid]

    def _kill_overdue(self) -> None:
        """A job past its time limit (a hung solver, an unreachable cluster) fails rather than hold its slot for ever."""
        now = time.monotonic()
        for jid, r in list(self._running.items()):
            if now - r.started > self.job_timeout_s:
                self._running.pop(jid)
                _terminate(r.proc)
                r.conn.close()
                self.store.finish(jid, "failed", message=f"stopped after the job time limit of {self.job_timeout_s:g} s "
                                                         "(sea-tune serve --job-timeout)")

    def _kill_cancelled(self) -> None:
        with self._lock:
            ids, self._cancel = self._cancel, set()
        for jid in ids:
            r = self._running.pop(jid, None)
            if r is not None:
                _terminate(r.proc)
                r.conn.close()


def _terminate(proc: Any) -> None:
    """SIGTERM, then SIGKILL if the process is still there after :data:`KILL_AFTER_S`."""
    if proc.is_alive():
        proc.terminate()
        proc.join(KILL_AFTER_S)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
