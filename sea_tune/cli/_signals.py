"""Ctrl-C (SIGINT) and SIGTERM for the command line: stop within a fraction of a second, whatever runs.

Python's default, a ``KeyboardInterrupt`` raised wherever the main thread is,
does not stop a solve. CasADi's IPOPT interface polls Python's signals from
its iteration callback (``PyErr_CheckSignals``), so the exception is raised
inside IPOPT, where CasADi catches it ("KeyboardInterruptException"), ends
that one IPOPT call with ``NonIpopt_Exception_Thrown`` and clears it: the
tuner goes on to its next start and can still finish ``optimal``, exit 0.
Clarabel does not poll at all, so the exception waits for the end of the
call. Hence:

* :func:`run_interruptibly` runs the work on a worker thread while the main
  thread waits in short, interruptible waits. Python runs signal handlers
  in the main thread only, so CasADi's poll from the worker finds nothing
  to swallow, and both solvers release the GIL while they compute, so the
  main thread runs the handler within milliseconds (Clarabel holds the GIL
  while it sets a problem up: milliseconds for sea_tune's problems, 0.4 s
  for a dense 60x60 semidefinite one);
* :func:`signals_handled` installs handlers that raise :class:`Interrupted`
  in the main thread. The first signal wins; later ones are ignored while
  the CLI cleans up (a temporary file being written is removed by
  :func:`~sea_tune._io.write_atomic` as the exception passes) and prints
  one line. Then :func:`exit_now` ends the process with ``os._exit``: a
  solver thread cannot be stopped from outside, and an interpreter shutdown
  around a running IPOPT is not safe;
* a signal that was ignored when the process started (SIGINT for the
  background job of a non-interactive shell, for instance) stays ignored,
  as Python itself does.
"""

from __future__ import annotations

import os
import signal
import sys
from contextlib import contextmanager

# This module is imported before the handlers are in (see cli.main), so it imports only what is
# already loaded at start-up: threading and typing (4 to 8 ms each) wait until they are needed.
TYPE_CHECKING = False
if TYPE_CHECKING:
    import threading
    from collections.abc import Callable, Iterator
    from typing import Any, TypeVar

    T = TypeVar("T")

#: the signals that stop a command
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: seconds between the main thread's checks while a worker runs; handlers run sooner (waits are interruptible)
POLL_S = 0.05


class Interrupted(BaseException):
    """Raised in the main thread by SIGINT or SIGTERM; a BaseException, like KeyboardInterrupt.

    Attributes
    ----------
    signum : int
    name : str
        ``"SIGINT"`` or ``"SIGTERM"``.
    exit_code : int
        128 + the signal number, as a shell reports a process the signal
        ended: 130 for SIGINT, 143 for SIGTERM.
    abandoned : threading.Thread or None
        Set by :func:`run_interruptibly`: its worker, still running.
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        #: a worker thread still running the interrupted work, if any
        self.abandoned: threading.Thread | None = None
        super().__init__(f"interrupted by {self.name}")


#: the signals received by :func:`_raise`, in order (the first one is the one reported)
_received: list[int] = []


def received() -> Interrupted | None:
    """The interrupt of the first signal received, if any, for an exception that is no longer :class:`Interrupted`.

    A library may turn the exception raised by the handler into its own: an
    interrupted ``import numpy`` raises ``ImportError`` ("PyCapsule_Import
    could not import module datetime"). The signal still ends the command.
    """
    return Interrupted(_received[0]) if _received else None


def _raise(signum: int, frame: Any) -> None:
    _received.append(signum)
    for s in SIGNALS:  # the first signal wins: no second exception in the middle of the clean-up
        if signal.getsignal(s) is _raise:
            signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextmanager
def signals_handled() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread.

    Outside the main thread (an embedding application's worker) there is
    nothing to install and the block runs as it is.
    """
    old = {s: signal.getsignal(s) for s in SIGNALS}
    try:
        for s, h in old.items():
            if h != signal.SIG_IGN:  # respect a signal ignored by whoever started us
                signal.signal(s, _raise)
    except ValueError:  # not the main thread (an embedding application's worker): nothing to install
        yield
        return
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def run_interruptibly(fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)`` on a worker thread, the main thread waiting so that signals stay prompt.

    Returns what ``fn`` returns and raises what it raises. An
    :class:`Interrupted` raised while waiting propagates at once, with the
    still-running worker (a daemon thread) as its ``abandoned`` attribute,
    for the caller to end the process with :func:`exit_now`.
    """
    import threading

    from .._fork import waiting

    box: dict[str, Any] = {}
    done = threading.Event()

    def work() -> None:
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread, raised there
            box["error"] = exc
        finally:
            done.set()

    t = threading.Thread(target=work, name="sea-tune-worker", daemon=True)
    with waiting():  # this thread only waits, holding no lock the worker's forked child could need (sea_tune._fork)
        t.start()
        try:
            # not Thread.join: on Python 3.11 a join interrupted by a handler's exception marks the
            # thread stopped while it runs on (bpo-45274's fix), and the interpreter's exit then kills
            # it inside IPOPT ("FATAL: exception not rethrown", SIGABRT)
            while not done.wait(POLL_S):
                pass
        except Interrupted as exc:
            exc.abandoned = t
            raise
    if "error" in box:
        raise box["error"]
    return box["value"]


def exit_now(code: int) -> None:
    """Flush stdout and stderr and end the process at once with ``code``, worker threads and all."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe, a closed file
            pass
    os._exit(code)
