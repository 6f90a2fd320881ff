"""The problem file as every subcommand reads it: one loader, so one set of rules for every key."""

from __future__ import annotations

from typing import Any


def load(path: str | None, *, ideal: bool = False) -> tuple[Any, Any]:
    """``(Problem, TuneSpec)``: the problem file ``path`` (None: the built-in one), every table checked
    (see :func:`sea_tune.bench.checked.read_checked`, which the tuning service uses too)."""
    from ..bench.checked import read_checked

    return read_checked(path, ideal=ideal)


def check_sizes(args: Any) -> None:
    """The sizes a command line sets (``--points``, ``--samples``, ``--response``, ``--workers``), within ``LIMITS``."""
    from .._validate import count, max_workers

    for dest, limit in (("points", "front_points"), ("samples", "robust_samples"), ("response", "response_points")):
        if getattr(args, dest, None) is not None:
            count(f"--{dest}", getattr(args, dest), limit)
    if getattr(args, "workers", None) is not None:  # a process each: 4 per CPU keeps the machine answering
        count("--workers", args.workers, "workers", high=max_workers())


def read_gains_file(path: str, controller: Any, problem: Any = None) -> tuple[Any, str | None]:
    """``(gains, status)``: a ``--gains FILE.json``, checked as strictly as a problem file, and the ``status`` of a
    ``solve --out`` result (None for plain gains), for the caller to refuse or warn about (see :func:`load_gains_file`).

    ``path``: a JSON file of at most ``LIMITS["input_bytes"]``, read as
    :func:`sea_tune.model.gains_file.gains_from_doc` reads a document (which
    says what it holds and what it refuses); unreadable, too large, too deep or
    invalid JSON is a :class:`~sea_tune.errors.ParameterError` too.
    """
    from .._io import parse_json, read_user_text
    from .._validate import LIMITS
    from ..model.gains_file import gains_from_doc

    where = f"gains file {path}"
    doc = parse_json(read_user_text(path, "gains file", max_bytes=int(LIMITS["input_bytes"].high)), where)
    return gains_from_doc(doc, controller, problem, where)


def load_gains_file(path: str, controller: Any, problem: Any = None) -> Any:
    """The gains of :func:`read_gains_file`, for ``robust`` and ``simulate``: a solve result whose status is not
    ``optimal`` (written with ``--out-always``) is used, with a warning on stderr that its gains are not certified."""
    import sys

    gains, status = read_gains_file(path, controller, problem)
    if status not in (None, "optimal"):
        print(f"sea-tune: warning: gains file {path} is a solve result with status {status!r}, not 'optimal': "
              "its gains are NOT certified passive (written with --out-always)", file=sys.stderr, flush=True)
    return gains
