"""The ``sea-tune`` entry point: the parser, built from one module per subcommand, and the error policy.

Every outcome has an exit code and, under ``--json``, one JSON object on stdout:

====  ==========================================================  =============================
code  outcome                                                     ``--json`` object
====  ==========================================================  =============================
0     success (``solve``: a certified, optimal answer)            the result
1     ``solve`` ended with another status (infeasible, ...);      the result
      ``pareto``: a point that is not certified, or no points;
      a physical limit found before solving (no design of the    ``{"status": "infeasible", ...}``
      controller can meet the target)
2     a user error: bad option, problem file, value or path      ``{"status": "error", ...}``
130   SIGINT (Ctrl-C)                                             ``{"status": "interrupted", ...}``
143   SIGTERM                                                     ``{"status": "interrupted", ...}``
====  ==========================================================  =============================

Errors and interrupts also print one line on stderr, ``sea-tune CMD: error: ...``
or ``sea-tune CMD: interrupted by SIGINT; ...``, and never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import json
import signal
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from ..errors import PhysicalLimitError, SeaTuneError
from . import analyze, export, identify, pareto, robust, simulate, solve
from ._signals import Interrupted, exit_now, signals_handled

EXIT_USER_ERROR = 2
#: The subcommands, in the order ``--help`` lists them. Each module has
#: ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
SUBCOMMANDS = (analyze, solve, pareto, robust, simulate, identify, export)


class _UsageError(Exception):
    """A command-line usage error, raised instead of argparse's exit so that main() reports it."""

    def __init__(self, parser: argparse.ArgumentParser, message: str) -> None:
        super().__init__(message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(self, message)


def build_parser() -> argparse.ArgumentParser:
    """The ``sea-tune`` argument parser."""
    p = _Parser(
        prog="sea-tune",
        description="Design, tune and compare certified-passive SEA torque controllers.",
        epilog="Exit codes: 0 success, 1 solve failed (infeasible, not_certified, ...), 2 user error, "
               "130 SIGINT, 143 SIGTERM. Under --json every outcome prints one JSON object.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in SUBCOMMANDS:
        sp = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(sp)
        sp.set_defaults(func=mod.run)
    return p


def _wants_json(argv: Sequence[str]) -> bool:
    """``--json`` among the arguments, abbreviations included, for errors that come before parsing ends."""
    return any(len(a) >= 3 and "--json".startswith(a) for a in argv)


def _prog(argv: Sequence[str]) -> str:
    names = {m.NAME for m in SUBCOMMANDS}
    return " ".join(["sea-tune"] + [a for a in argv if a in names][:1])


def _report(prog: str, kind: str, message: str, as_json: bool, **extra: Any) -> None:
    """One line on stderr and, under ``--json``, one object on stdout."""
    message = " ".join(message.splitlines())
    try:  # a closed pipe must not turn the report of one failure into a traceback of another
        if as_json:
            status = kind if kind in ("interrupted", "infeasible") else "error"
            print(json.dumps({"status": status, "message": message, **extra}), flush=True)
        print(f"{prog}: {kind}: {message}" if kind != "interrupted" else f"{prog}: {message}", file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``sea-tune`` command line (``argv``: default ``sys.argv[1:]``) and return the exit code
    (:func:`console` is the installed script)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with signals_handled():
        try:
            return _main(argv)
        except (Interrupted, KeyboardInterrupt) as exc:
            stop = exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)  # before our handler was in
            _report(_prog(argv), "interrupted", f"{stop}; stopped without writing any file", _wants_json(argv),
                    signal=stop.name)
            if stop.abandoned is not None:
                exit_now(stop.exit_code)  # the solver thread cannot be stopped, only left behind
            return stop.exit_code


def console() -> int:
    """The ``sea-tune`` console script and ``python -m sea_tune.cli``: :func:`main`, then a quick exit.

    After the command, the cyclic garbage collector's final passes over the
    solve's object graph (exact polynomials, CasADi functions) would cost 0.1
    to 0.2 s of every call at interpreter exit; freezing the heap skips them.
    Every file the commands write is closed and renamed into place before
    they return, and objects freed by reference counting are still
    finalised at exit; garbage caught in reference cycles is not collected
    (so nothing the commands rely on may wait for a cycle's finaliser).
    """
    code = main()
    gc.freeze()
    return code


def _main(argv: list[str]) -> int:
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as exc:
        sys.stderr.write(exc.parser.format_usage())
        _report(exc.parser.prog, "error", str(exc), _wants_json(argv))
        return EXIT_USER_ERROR
    try:
        return int(args.func(args))
    except PhysicalLimitError as exc:  # the actuator cannot do it: a failed tuning, not a user error
        _report(f"sea-tune {args.command}", "infeasible", str(exc), getattr(args, "json", False))
        return 1
    except SeaTuneError as exc:
        _report(f"sea-tune {args.command}", "error", str(exc), getattr(args, "json", False))
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. piped into `head`
        return 0
