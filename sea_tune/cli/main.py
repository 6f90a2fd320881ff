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

# Only the signal handling is imported here: the console script imports this module before it can
# install any handler, so every import below main()'s ``signals_handled`` is one more moment in which
# a Ctrl-C would be a traceback and a SIGTERM a silent death.
import gc
import signal
import sys

from ._signals import Interrupted, exit_now, received, signals_handled

TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Sequence
    from types import ModuleType
    from typing import Any

EXIT_USER_ERROR = 2
#: The subcommands, in the order ``--help`` lists them: each is the module ``sea_tune.cli.NAME``, with
#: ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = ("analyze", "solve", "pareto", "robust", "simulate", "identify", "export", "serve")
#: Per command, the options naming files it writes and files it reads (argparse ``dest`` names): every
#: output gets the same pre-flight check before any work (see :func:`sea_tune._io.check_outputs`).
PATHS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "analyze": ((), ("problem",)),
    "solve": (("out",), ("problem",)),
    "pareto": (("out", "plot"), ("problem",)),
    "robust": (("out",), ("problem", "gains")),
    "simulate": (("log", "plot"), ("problem", "gains")),
    "identify": (("plot",), ("log", "problem")),
    "export": (("out",), ("problem", "gains")),
}


def subcommands() -> tuple[ModuleType, ...]:
    """The subcommand modules, imported on first use."""
    import importlib

    return tuple(importlib.import_module(f".{name}", __package__) for name in COMMANDS)


def build_parser() -> Any:
    """The ``sea-tune`` argument parser (an :class:`argparse.ArgumentParser`)."""
    from ._parser import build_parser as build

    return build(subcommands())


def _wants_json(argv: Sequence[str]) -> bool:
    """``--json`` among the arguments, abbreviations included, for errors that come before parsing ends."""
    return any(len(a) >= 3 and "--json".startswith(a) for a in argv)


def _prog(argv: Sequence[str]) -> str:
    return " ".join(["sea-tune"] + [a for a in argv if a in COMMANDS][:1])


def _report(prog: str, kind: str, message: str, as_json: bool, **extra: Any) -> None:
    """One line on stderr and, under ``--json``, one object on stdout."""
    import json

    message = " ".join(message.splitlines())
    try:  # stderr first: a closed stdout must not cost the one line (nor turn into a traceback)
        print(f"{prog}: {kind}: {message}" if kind != "interrupted" else f"{prog}: {message}", file=sys.stderr, flush=True)
        if as_json:
            status = kind if kind in ("interrupted", "infeasible") else "error"
            print(json.dumps({"status": status, "message": message, **extra}), flush=True)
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
            return _interrupted(argv, stop)
        except BaseException:
            stop = received()  # our Interrupted, turned into another exception by the code it interrupted
            if stop is None:
                raise
            return _interrupted(argv, stop)


def _interrupted(argv: Sequence[str], stop: Interrupted) -> int:
    """Report an interrupt in one line (and one JSON object) and return its exit code, or end the process."""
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

    A signal after the command is done, while the interpreter exits, ends
    the process with its exit code at once (``os._exit``) rather than
    interrupting the exit.

    An interrupt ends the process with ``os._exit``, so a process pool's
    semaphores are never released by their finalisers; multiprocessing's
    resource tracker (a process of its own, which inherits ``-W`` options)
    then unlinks them, as it should, and would add a two-line warning to the
    one line an interrupt promises: that warning is switched off for it.
    """
    sys.warnoptions.append(_QUIET_TRACKER)  # read when the tracker (or a worker) is spawned, never in this process
    for stream in (sys.stdout, sys.stderr):  # a name the terminal's encoding cannot show is escaped, not a traceback
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError):  # not a text stream we may reconfigure
            pass
    code = main()
    for s in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, lambda signum, frame: exit_now(128 + signum))
    gc.freeze()
    return code


#: the -W option that silences the resource tracker's "leaked semaphore objects" warning (see console)
_QUIET_TRACKER = "ignore:resource_tracker:UserWarning:multiprocessing.resource_tracker"


def _check_paths(args: Any) -> None:
    """Every output the command writes, checked before any work (see :data:`PATHS`)."""
    from .._io import check_outputs

    outputs, inputs = PATHS.get(args.command, ((), ()))
    flag = lambda dest: "--" + dest.replace("_", "-")  # noqa: E731
    check_outputs({flag(d): getattr(args, d, None) for d in outputs}, {flag(d): getattr(args, d, None) for d in inputs})


def _main(argv: list[str]) -> int:
    from ..errors import PhysicalLimitError, SeaTuneError
    from ._parser import UsageError

    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:  # one line, as every user error (the usage is one --help away)
        _report(exc.parser.prog, "error", f"{exc} (see {exc.parser.prog} --help)", _wants_json(argv))
        return EXIT_USER_ERROR
    try:
        _check_paths(args)
        return int(args.func(args))
    except PhysicalLimitError as exc:  # the actuator cannot do it: a failed tuning, not a user error
        _report(f"sea-tune {args.command}", "infeasible", str(exc), getattr(args, "json", False))
        return 1
    except SeaTuneError as exc:
        _report(f"sea-tune {args.command}", "error", str(exc), getattr(args, "json", False))
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. piped into `head`
        return 0
