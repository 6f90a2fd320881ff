"""The problem file as every subcommand reads it: one loader, so one set of rules for every key."""

from __future__ import annotations

from typing import Any


def load(path: str | None, *, ideal: bool = False) -> tuple[Any, Any]:
    """Read and validate the whole problem file, ``[tune]`` and ``[bench]`` included, the same way for every command.

    ``analyze`` does not tune and ``solve`` does not simulate, yet a table one
    command accepted and another rejected would be the same file judged
    twice: every command checks every table here, before any work. The
    scenarios of ``[tune]`` are built too, so that a plant error that takes
    a scenario's plant out of range is found by every command. The rules of
    ``[tune]`` that depend on the controller being tuned (which gains it can
    free or bound, which sensors it uses) are left to ``solve``, which names
    the controller.

    Parameters
    ----------
    path : str or None
        TOML problem file; None for the built-in default problem.
    ideal : bool
        ``--ideal``: the problem on the paper's continuous model (its
        ``[implementation]`` table ignored).

    Returns
    -------
    (Problem, TuneSpec)
    """
    from ..bench.plant import BenchSettings  # light: the simulator's kernel is imported when a run starts
    from ..model.problem import load_problem
    from ..tuning.spec import spec_from_problem  # light: no solver is imported

    prob = load_problem(path)
    spec = spec_from_problem(prob)
    BenchSettings.from_problem(prob)
    if spec.scenarios:  # each corner's plant and delay validated as solve builds them
        from ..tuning.scenarios import scenarios_of

        scenarios_of(prob, spec)
    return (prob.ideal() if ideal else prob), spec


def check_sizes(args: Any) -> None:
    """The sizes a command line sets (``--points``, ``--samples``, ``--response``, ``--workers``), within ``LIMITS``."""
    from .._validate import count, max_workers

    for dest, limit in (("points", "front_points"), ("samples", "robust_samples"), ("response", "response_points")):
        if getattr(args, dest, None) is not None:
            count(f"--{dest}", getattr(args, dest), limit)
    if getattr(args, "workers", None) is not None:  # a process each: 4 per CPU keeps the machine answering
        count("--workers", args.workers, "workers", high=max_workers())


#: gain names that are frequencies (Hz), and damping ratios, rather than plain gains
_FREQUENCY_GAINS = ("filter_hz", "inner_filter_hz", "reference_hz")
_RATIO_GAINS = ("reference_damping",)


def read_gains_file(path: str, controller: Any, problem: Any = None) -> tuple[Any, str | None]:
    """``(gains, status)``: a ``--gains FILE.json``, checked as strictly as a problem file, and the ``status`` of a
    ``solve --out`` result (None for plain gains), for the caller to refuse or warn about (see :func:`load_gains_file`).

    Parameters
    ----------
    path : str
        JSON file, at most ``LIMITS["input_bytes"]`` long: ``{name: value}``
        (every gain of the controller; MRAC's ``rho``, ``sigma``, ``b_hat``
        and ``c_hat`` may be left out), or the document ``sea-tune solve
        --out`` writes (its ``"gains"`` object).
    controller : Controller
        The ``--controller`` the gains are for.
    problem : Problem, optional
        With an ``[implementation]``, frequencies must lie below its Nyquist
        frequency.

    Returns
    -------
    (Gains, str or None)

    Raises
    ------
    ParameterError
        Unreadable, too large, too deep or invalid JSON; not an object;
        unknown or missing gains; a solve result of another controller, or
        one without gains; a value that is not finite, of the wrong sign, out
        of ``LIMITS`` or, for a filter or reference frequency, at or above
        the Nyquist frequency.

    """
    from .._io import parse_json, read_user_text
    from .._validate import LIMITS
    from ..errors import ParameterError

    where = f"gains file {path}"
    doc = parse_json(read_user_text(path, "gains file", max_bytes=int(LIMITS["input_bytes"].high)), where)
    status = None
    if isinstance(doc, dict) and ("gains" in doc or "status" in doc):  # a solve result, or {"gains": {...}}
        status = doc.get("status")
        doc = _solve_result_gains(doc, where, controller)
    if not isinstance(doc, dict):
        raise ParameterError(f"{where} must hold a JSON object of gains, e.g. {{\"KP\": 2.7, \"KD\": 0.095}}")
    try:
        gains = controller.gains_from_dict(doc)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    nyquist = None if problem is None or problem.implementation is None else problem.implementation.nyquist_hz
    for key, x in gains.as_dict().items():
        _check_gain(where, key, x, nyquist)
    return gains, (None if status is None else str(status))


def load_gains_file(path: str, controller: Any, problem: Any = None) -> Any:
    """The gains of :func:`read_gains_file`, for ``robust`` and ``simulate``: a solve result whose status is not
    ``optimal`` (written with ``--out-always``) is used, with a warning on stderr that its gains are not certified."""
    import sys

    gains, status = read_gains_file(path, controller, problem)
    if status not in (None, "optimal"):
        print(f"sea-tune: warning: gains file {path} is a solve result with status {status!r}, not 'optimal': "
              "its gains are NOT certified passive (written with --out-always)", file=sys.stderr, flush=True)
    return gains


def _solve_result_gains(doc: dict[str, Any], where: str, controller: Any) -> Any:
    """The gains object of a ``solve --out`` result, after checking its controller (its status is the caller's)."""
    from ..errors import ParameterError, UnknownControllerError
    from ..model.controllers import get_controller

    name = doc.get("name", doc.get("controller"))
    try:
        theirs = get_controller(name).name if isinstance(name, str) else None
    except UnknownControllerError:
        theirs = None
    if name is not None and theirs != controller.name:
        raise ParameterError(f"{where} is a solve result for controller {name!r}, not {controller.name!r}; "
                             f"pass --controller {name} or the result of solve --controller {controller.name}")
    if not isinstance(doc.get("gains"), dict):
        raise ParameterError(f"{where} is a solve result with status {doc.get('status')!r} and no gains; "
                             "solve again, or give a JSON object of gains")
    return doc["gains"]


def _check_gain(where: str, key: str, x: float, nyquist: float | None) -> None:
    """One gain's range: a frequency in ``LIMITS["frequency"]`` and below Nyquist; any other within ``LIMITS["gain"]``."""
    from .._validate import positive, within
    from ..errors import ParameterError

    field = f"{where}: {key}"
    if key in _FREQUENCY_GAINS:
        positive(field, x, limit="frequency")
        if nyquist is not None and x >= nyquist:
            raise ParameterError(f"{field} = {x:g} Hz is at or above the Nyquist frequency {nyquist:g} Hz of the "
                                 "problem's [implementation]; give a frequency below it")
    elif key in _RATIO_GAINS:
        positive(field, x, limit="damping_ratio")
    elif x != 0 and key not in ("alpha", "inner_alpha"):  # alpha is checked in [0, 1] by its type
        within(f"|{key}| in {where}", abs(x), "gain")
