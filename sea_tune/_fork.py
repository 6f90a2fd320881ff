"""Work shared with one forked child where that is safe and pays: a tuner's starts, a report's figures.

The tuner's multi-start solves are IPOPT calls that hold the GIL (two
threads on two cores ran the eight default starts in 2.3 s against 2.8 s
serially), so a second core is used through ``fork``: the child inherits the
built NLP as it is (a CasADi solver cannot be pickled in useful time: 70 MB
and 0.7 s), takes tasks from the same queue, and sends its results back
through a pipe. Each task's result is the same wherever it runs, so the
answer does not depend on the split.

Fork is used only where it is safe (:func:`can_fork`): Linux, no other
thread that might hold a lock the child needs (a web service's or a
notebook's threads), two cores in this process's affinity, and a core not
already taken by the load. The CLI's main thread, which only waits for its
worker thread to finish so that Ctrl-C stays prompt, is declared with
:func:`waiting`. ``SEA_TUNE_FORK=0`` in the environment (or :func:`disable`)
turns it off: every task then runs here, in order.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

T = TypeVar("T")

__all__ = ["Child", "can_fork", "disable", "fork_child", "fork_map", "waiting"]

if sys.version_info >= (3, 12):  # it warns of any other thread at every fork; can_fork has judged the ones here
    warnings.filterwarnings("ignore", message=r".*fork\(\) may lead to deadlocks", category=DeprecationWarning,
                            module=r"sea_tune\._fork")

#: threads that only wait (on an event, with no lock of the library held) while others work
_WAITING: set[int] = set()
_DISABLED = False
#: at most this many tasks (two bytes each must fit the pipe before the child reads: one 4 KiB page, the
#: smallest pipe Linux gives a user over its pipe quota)
MAX_TASKS = 2048
#: once this process has done its share, the child gets this long, or 4x the time this share took, s
CHILD_GRACE_S = 60.0


def disable() -> None:
    """Never fork in this process (a front's pool workers: their siblings already take the cores)."""
    global _DISABLED
    _DISABLED = True


@contextmanager
def waiting() -> Iterator[None]:
    """Declare this thread as only waiting while the block runs, so that the others may fork."""
    ident = threading.get_ident()
    _WAITING.add(ident)
    try:
        yield
    finally:
        _WAITING.discard(ident)


def can_fork() -> bool:
    """Whether work may be shared with a forked child here.

    Linux (its parent-death signal ends a child with its parent; elsewhere
    a supervisor's SIGKILL would leave the child solving, and macOS forks
    unsafely after threads); not disabled (:func:`disable`, ``SEA_TUNE_FORK=0``);
    every other thread declared :func:`waiting` (a fork copies one thread,
    and a lock another thread holds would stay held in the child); and two
    cores, with the last minute's load average leaving one beside this
    process (on a busy machine a second process only competes with the first;
    ``SEA_TUNE_FORK=force`` skips this last test).
    """
    mode = os.environ.get("SEA_TUNE_FORK", "1").strip()
    if _DISABLED or mode == "0" or not sys.platform.startswith("linux"):
        return False
    if signal.getsignal(signal.SIGCHLD) is signal.SIG_IGN:  # children reaped by the kernel: no exit status to read
        return False
    me = threading.get_ident()
    if any(t.ident != me and t.ident not in _WAITING for t in threading.enumerate()):
        return False
    cores = len(os.sched_getaffinity(0))
    if cores < 2:
        return False
    if mode == "force":  # whatever the load (the tests of a forked solve's interruption)
        return True
    try:
        return os.getloadavg()[0] <= cores - 0.5  # the load counts this process too
    except OSError:  # no load average here (some sandboxes)
        return False


def child_setup() -> None:
    """In a forked child: Ctrl-C to the process group ends it too, and so does its parent's death (Linux).

    A signal the parent ignores (a service's job process ignores SIGINT,
    which is its server's to handle) stays ignored.
    """
    for s in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, signal.SIG_DFL)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _claims(fd: int) -> Iterator[int]:
    """Task indices taken from the shared queue, two bytes each, until it is empty (both processes read it)."""
    while True:
        b = os.read(fd, 2)
        if len(b) < 2:
            return
        yield int.from_bytes(b, "little")


def fork_map(fn: Callable[[int], T], n: int) -> list[T]:
    """``[fn(0), ..., fn(n - 1)]``, the tasks shared with one forked child when :func:`can_fork`.

    Both processes take the next task from one queue, so a long task does
    not hold the other's back. ``fn`` must give the same result in either
    process (no side effects that a later task reads) and a picklable one.
    Whatever the child did not deliver (it died, was killed, or ran out of
    time: :data:`CHILD_GRACE_S`) is done here, so the list is always whole;
    an exception of ``fn`` here propagates (the child is killed and reaped).
    """
    if n < 2 or n > MAX_TASKS or not can_fork():
        return [fn(i) for i in range(n)]
    tasks_r: int | None = None
    child: Child | None = None
    try:
        try:
            tasks_r, tasks_w = os.pipe()
        except OSError:  # out of file descriptors: serially
            return [fn(i) for i in range(n)]
        queue = b"".join(i.to_bytes(2, "little") for i in range(n))
        try:
            whole = os.write(tasks_w, queue) == len(queue)
        finally:
            os.close(tasks_w)  # both only read it: empty means done
        child = fork_child(lambda: {i: fn(i) for i in _claims(tasks_r)}) if whole else None
        if child is None:  # no process to spare
            return [fn(i) for i in range(n)]
        t0 = time.monotonic()
        mine = {i: fn(i) for i in _claims(tasks_r)}
        theirs = child.result(max(CHILD_GRACE_S, 4.0 * (time.monotonic() - t0)))
    finally:
        if tasks_r is not None:
            os.close(tasks_r)
        if child is not None:
            child.close()
    for i in range(n):
        if i not in mine and i not in theirs:
            mine[i] = fn(i)
    return [mine[i] if i in mine else theirs[i] for i in range(n)]


def fork_child(produce: Callable[[], dict[Any, Any]]) -> Child | None:
    """A forked child that sends ``produce()`` (a dict, pickled) back through a pipe and ends; None if no fork.

    SIGINT and SIGTERM are blocked across the fork, so that no Python
    handler runs in the child before it is set up: the child resets them
    (:func:`child_setup`), unblocks them (a pending one then ends it), and
    leaves with ``os._exit`` whatever happens (no exit handlers, no flushing
    of the parent's buffers, no unwinding into the caller's code). The
    parent-death signal is tied to the forking thread, which must reap the
    child (:meth:`Child.close`) before it ends.
    """
    try:
        read, write = os.pipe()
    except OSError:
        return None
    parent = os.getpid()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        pid = os.fork()
    except OSError:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        os.close(read)
        os.close(write)
        return None
    if pid == 0:
        code = 1
        try:
            child_setup()
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            if os.getppid() == parent:  # else the parent died before the death signal was armed
                os.close(read)
                data = pickle.dumps(produce(), protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(write, "wb") as fh:
                    fh.write(data)
                code = 0
        except BaseException:  # noqa: BLE001 - the child's failure is the parent's to handle: it does the work itself
            pass
        finally:
            os._exit(code)
    os.close(write)
    child = Child(pid, read)
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending signal's handler may run from here on
    except BaseException:
        child.close()
        raise
    return child


class Child:
    """A forked child's result pipe and process: read with a deadline, then reap (killed if it still runs)."""

    def __init__(self, pid: int, fd: int) -> None:
        self.pid: int | None = pid
        self.fd: int | None = fd

    def result(self, timeout_s: float) -> dict[int, Any]:
        """The child's results by task; ``{}`` if it failed or missed the deadline (then it is killed)."""
        if self.fd is None:
            return {}
        fd, self.fd = self.fd, None
        chunks, deadline = [], time.monotonic() + timeout_s
        poller = select.poll()  # not select.select: a process with 1024 files open has descriptors beyond its reach
        poller.register(fd, select.POLLIN | select.POLLHUP)
        with os.fdopen(fd, "rb", buffering=0) as fh:
            while True:  # to the child's end of file, or the deadline: a stuck child must not hang us
                left = max(0.0, deadline - time.monotonic())
                if not poller.poll(left * 1000.0):  # what is ready is read even at the deadline
                    self.reap(kill=True)
                    return {}
                chunk = fh.read(1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
        if self.reap() != 0:
            return {}
        try:
            got = pickle.loads(b"".join(chunks))  # from our own child, through our own pipe
        except (pickle.UnpicklingError, EOFError, ValueError):
            return {}
        return got if isinstance(got, dict) else {}

    def reap(self, kill: bool = False) -> int | None:
        """Wait for the child (killed first with ``kill``); its exit status, or None if there was none."""
        if self.pid is None:
            return None
        if kill:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        pid, self.pid = self.pid, None
        try:
            _, status = os.waitpid(pid, 0)
        except ChildProcessError:  # reaped by someone else (SIGCHLD ignored, a child watcher): no status
            return None
        return os.waitstatus_to_exitcode(status)

    def close(self) -> None:
        """Close the pipe if still open and kill and reap the child if it still runs (an exception passing)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        self.reap(kill=True)
