"""Where the points of a front or a robustness study run: in this process, a process pool, or a Dask cluster.

Any :class:`concurrent.futures.Executor` will do. A task is a module-level
function of plain data (a dict in, a dict out), so that it pickles to any
worker. :func:`run_graph` submits tasks as their inputs become known and
builds every task's input from the *results* of the tasks it depends on,
never from which worker finished first: the outcome is the same on one core
or a cluster. A task that raises, or a worker that dies, becomes that task's
failure record and the others go on.

Dask (``dask.distributed``) is imported only by :func:`dask_executor`, and
only when a scheduler address is given (the ``[cluster]`` extra).
"""

from __future__ import annotations

import concurrent.futures as cf
import traceback
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError

#: seconds to wait for a Dask scheduler before giving up
SCHEDULER_TIMEOUT_S = 10.0


class SerialExecutor(cf.Executor):
    """Run each task when it is submitted, in the calling thread: the default executor."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - delivered through the future, as a pool would
            fut.set_exception(exc)
        return fut


def _warm_worker() -> None:
    """Process-pool initialiser: load the tuner once per worker, not inside the first task; no forked starts
    (the pool's other workers take the other cores)."""
    import sea_tune.tuning.solve  # noqa: F401
    from sea_tune._fork import disable

    disable()


def _ready() -> None:
    """A no-op task: submitting one per worker starts them all at once, while the caller still plans."""


@contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None,
                  timeout_s: float = SCHEDULER_TIMEOUT_S) -> Iterator[cf.Executor]:
    """The executor of ``--workers N`` / ``--scheduler ADDRESS``, closed on exit.

    Parameters
    ----------
    workers : int, optional
        More than 1: a process pool of that many workers (spawned, so that a
        worker never inherits a half-held lock of this process's threads).
        1 or None: :class:`SerialExecutor`.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``"tcp://127.0.0.1:8786"``.
    timeout_s : float
        How long to try to reach the scheduler, s.

    Raises
    ------
    ParameterError
        ``workers`` is not a positive integer; both are given; the scheduler
        cannot be reached (or dask.distributed is not installed).
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"--workers must be a whole number >= 1, got {workers!r}")
    if scheduler is not None and workers not in (None, 1):
        raise ParameterError("give --workers or --scheduler, not both (the cluster's workers are the scheduler's)")
    if scheduler is not None:
        with dask_executor(scheduler, timeout_s) as ex:
            yield ex
    elif workers is not None and workers > 1:
        import multiprocessing

        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_warm_worker)
        for _ in range(workers):  # the pool spawns on demand: start every worker now, beside the preflight
            pool.submit(_ready)
        try:
            yield pool
        except BaseException:
            # an error or an interrupt (Ctrl-C): stop now rather than wait for the solves in flight
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    else:
        yield SerialExecutor()


@contextmanager
def dask_executor(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> Iterator[cf.Executor]:
    """A :class:`concurrent.futures.Executor` on the Dask cluster at ``address`` (``Client(...).get_executor()``).

    Raises
    ------
    ParameterError
        dask.distributed is missing, or the scheduler does not answer within ``timeout_s``.
    """
    if not isinstance(address, str) or not address.strip():
        raise ParameterError(f"--scheduler must be an address such as tcp://127.0.0.1:8786, got {address!r}")
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler needs dask.distributed: pip install 'sea_tune[cluster]'") from None
    try:
        client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a malformed address
        words = " ".join(str(exc).split()) or type(exc).__name__
        raise ParameterError(f"--scheduler: cannot reach a Dask scheduler at {address} within {timeout_s:g} s "
                             f"({words[:200]}); check the address and that the scheduler runs") from None
    try:
        yield client.get_executor(pure=False)
    finally:
        client.close()


@dataclass(frozen=True)
class Task:
    """One unit of work in :func:`run_graph`.

    Attributes
    ----------
    key : hashable
        Unique name (a string, or a frozen key such as :class:`~sea_tune.fronts.tasks.TaskKey`);
        ``str(key)`` orders the tasks that finish together.
    fn : callable
        Module-level function of one plain-data argument.
    payload : callable
        Builds ``fn``'s argument from ``{dependency key: its result}``.
    deps : tuple
        Keys of the tasks whose results ``payload`` needs.
    points : int
        How many points of a sweep it finishes (for the progress count).
    """

    key: Hashable
    fn: Callable[[Any], Any]
    payload: Callable[[Mapping[Any, Any]], Any]
    deps: tuple[Hashable, ...] = ()
    points: int = 1


def crash_record(exc: BaseException) -> dict[str, Any]:
    """The failure record of a task that raised: its type, words and where."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
    return {"crashed": f"{type(exc).__name__}: {exc}{where}"}


def run_graph(executor: cf.Executor, tasks: Sequence[Task],
              progress: Callable[[int, int], None] | None = None) -> dict[Any, Any]:
    """Run ``tasks`` on ``executor``, each as soon as its dependencies have finished.

    A task's input is built from its dependencies' results only, so the
    results do not depend on the executor or on the order in which workers
    finish. A task that raises (or whose worker dies) gets
    :func:`crash_record` as its result; so does a task whose ``payload``
    raises.

    Parameters
    ----------
    executor : concurrent.futures.Executor
    tasks : sequence of Task
    progress : callable, optional
        ``progress(done, total)`` in points, after each task.

    Returns
    -------
    dict
        ``{key: result}``.
    """
    graph = _Graph(executor, tasks, progress)
    graph.launch()
    while graph.running or graph.waiting:
        if not graph.running:  # dependencies on tasks that do not exist
            missing = sorted({str(d) for t in graph.waiting for d in t.deps if d not in graph.by_key})
            raise ValueError(f"tasks depend on unknown keys {missing}")
        finished, _ = cf.wait(list(graph.running), return_when=cf.FIRST_COMPLETED)
        for fut in sorted(finished, key=lambda f: str(graph.running[f])):
            key = graph.running.pop(fut)
            try:
                graph.finish(key, fut.result())
            except Exception as exc:  # noqa: BLE001 - a worker's crash, a broken pool, an unpicklable result
                graph.finish(key, crash_record(exc))
        graph.launch()
    return graph.results


class _Graph:
    """The state of one :func:`run_graph`: results so far, the tasks running and those waiting for inputs."""

    def __init__(self, executor: cf.Executor, tasks: Sequence[Task], progress: Callable[[int, int], None] | None) -> None:
        self.by_key = {t.key: t for t in tasks}
        if len(self.by_key) != len(tasks):
            raise ValueError("task keys must be unique")
        self.executor, self.progress = executor, progress
        self.results: dict[Any, Any] = {}
        self.running: dict[cf.Future, Hashable] = {}
        self.waiting = list(tasks)
        self.total = sum(t.points for t in tasks)
        self.done = 0

    def launch(self) -> None:
        """Submit every waiting task whose dependencies have finished."""
        still = []
        for t in self.waiting:
            if all(d in self.results for d in t.deps):
                try:
                    arg = t.payload({d: self.results[d] for d in t.deps})
                    self.running[self.executor.submit(t.fn, arg)] = t.key
                except Exception as exc:  # noqa: BLE001 - a failed submission is that task's failure
                    self.finish(t.key, crash_record(exc))
            else:
                still.append(t)
        self.waiting = still

    def finish(self, key: Hashable, value: Any) -> None:
        self.results[key] = value
        self.done += self.by_key[key].points
        if self.progress is not None:
            self.progress(self.done, self.total)
