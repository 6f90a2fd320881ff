"""A job of the tuning service: one of the CLI's commands, run through the library's API, giving its ``--json`` text.

Every runner takes the problem's text, the command's options (as the API's
request models hold them, with the command line's defaults) and a progress
callback, and returns the text the command prints under ``--json``: the same
result objects' ``to_dict``/``to_json``, so the schema is one. This module
runs in a job's own process (see :mod:`.worker`); it imports the library,
never the command line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from typing import Any

#: the kinds of job, the CLI's commands
KINDS = ("analyze", "solve", "pareto", "robust", "simulate", "identify", "export")
#: the modules a job process needs, loaded once by the pool's fork server rather than by every job
PRELOAD = ("sea_tune.design.analyze", "sea_tune.tuning.solve", "sea_tune.fronts.run", "sea_tune.fronts.robust",
           "sea_tune.bench.experiments", "sea_tune.export.api", "sea_tune.bench.checked")

Progress = Callable[..., None]


def run_job(kind: str, problem_text: str, options: Mapping[str, Any], progress: Progress | None = None,
            scheduler: str | None = None) -> str:
    """The ``--json`` text of ``sea-tune KIND`` on the problem ``problem_text`` with ``options``.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    problem_text : str
        The TOML problem file's text.
    options : mapping
        The command's options by their argparse names (``controller``, ``ideal``, ``points``, ...).
    progress : callable, optional
        ``progress(done, total)`` as the sweep goes.
    scheduler : str, optional
        A Dask scheduler's address: fronts and robustness studies run their points there.

    Raises
    ------
    SeaTuneError
        A user error, with the command's one-line message.
    """
    from ..errors import PhysicalLimitError

    try:
        obj = _RUNNERS[kind](problem_text, dict(options), progress, scheduler)
    except PhysicalLimitError as exc:  # the command prints {"status": "infeasible", ...} and exits 1
        return json.dumps({"status": "infeasible", "message": " ".join(str(exc).splitlines())})
    return obj if isinstance(obj, str) else _TEXT[kind](obj)


def result_object(kind: str, problem_text: str, options: Mapping[str, Any], result_text: str) -> Any:
    """The result object of a done job, for its report: read back from its JSON where the result type can
    (``solve``, ``pareto``), else computed again (the library is deterministic); None for a result with no object."""
    doc = json.loads(result_text)
    if doc.get("status") in ("infeasible", "diverged") and set(doc) == {"status", "message"}:
        return None
    if kind == "solve":
        from ..tuning.result import TuneResult

        return TuneResult.from_dict(doc)
    if kind == "pareto":
        from ..fronts.result import Front

        return Front.from_dict(doc)
    if kind in ("analyze", "robust", "simulate"):
        obj = _RUNNERS[kind](problem_text, dict(options), None, None)
        return None if isinstance(obj, str) else obj
    return None


def problem_of(problem_text: str, options: Mapping[str, Any], kind: str) -> Any:
    """The problem a job ran on (its model as the job's ``ideal`` option chose)."""
    return _load(problem_text, options, ideal=bool(options.get("ideal")) and kind not in ("analyze",))[0]


def _load(text: str, options: Mapping[str, Any], ideal: bool | None = None) -> tuple[Any, Any]:
    from ..bench.checked import read_checked

    return read_checked(text=text, where="problem", ideal=bool(options.get("ideal")) if ideal is None else ideal)


def _analyze(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    from .._validate import count
    from ..analysis.step import check_settling_band
    from ..design.analyze import analyze

    if o.get("response") is not None:
        count("response", o["response"], "response_points")
    prob, _ = _load(text, o, ideal=False)
    band = check_settling_band(float(o.get("settling_band", 0.02)))
    return analyze(prob, o.get("controller"), ideal=bool(o.get("ideal")), response=o.get("response"), settling_band=band)


def _solve(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    from dataclasses import replace

    from .._validate import within
    from ..errors import SeaTuneError
    from ..tuning.solve import solve

    prob, spec = _load(text, o)
    for key in ("method", "seed", "robustness", "overshoot_pct"):
        if o.get(key) is not None:
            spec = replace(spec, **{key: o[key]})
    if o.get("robustness") is not None:
        from ..tuning.scenarios import robustness_of

        robustness_of(prob, spec)
    bw = o.get("bandwidth_hz")
    if bw is not None:
        if not (math.isfinite(bw) and bw > 0):
            raise SeaTuneError(f"bandwidth_hz must be a positive number of Hz, got {bw!r}")
        within("bandwidth_hz", bw, "frequency")
    return solve(prob, o.get("controller", "cpid"), spec, bandwidth_hz=bw)


def _pareto(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    from .._validate import count
    from ..fronts.executors import make_executor
    from ..fronts.plan import preflight
    from ..fronts.run import run_plan
    from ..fronts.spec import FrontSpec

    points = count("points", int(o.get("points", 20)), "front_points")
    prob, spec = _load(text, o)
    plan = preflight(prob, o["controller"], o.get("x", "noise_rms"), o.get("y", "impedance_db"), points, spec,
                     FrontSpec(method=o.get("method", "epsilon")))
    with make_executor(None, scheduler) as ex:
        return run_plan(plan, ex, progress)


def _gains(o: Mapping[str, Any], ctrl: Any, prob: Any) -> tuple[Any, str | None]:
    from ..model.gains_file import gains_from_doc

    return gains_from_doc(o["gains"], ctrl, prob, "gains") if o.get("gains") is not None else (None, None)


def _robust(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    from .._validate import count
    from ..errors import SeaTuneError
    from ..fronts.executors import make_executor
    from ..fronts.robust import robustness
    from ..model.controllers import get_controller

    pct = float(o.get("error_pct", 10.0))
    if not (math.isfinite(pct) and 0 < pct < 100):
        raise SeaTuneError(f"error_pct must be a percentage between 0 and 100, got {pct!r}")
    samples = count("samples", int(o.get("samples", 32)), "robust_samples")
    prob, _ = _load(text, o)
    ctrl = get_controller(o["controller"])
    gains, _ = _gains(o, ctrl, prob)
    errors = {k: pct / 100.0 for k in (o.get("vary") or ("inertia", "stiffness"))}
    robustness(prob, ctrl.name, gains, errors, samples=0, corners=False)  # bad input raises here, on the nominal plant
    with make_executor(None, scheduler) as ex:
        return robustness(prob, ctrl.name, gains, errors, samples, True, seed=int(o.get("seed", 0)), executor=ex,
                          progress=progress)


def _simulate(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> Any:
    from ..analysis.step import check_settling_band
    from ..bench.experiments import BenchDiverged, simulate
    from ..model.controllers import get_controller

    prob, _ = _load(text, o, ideal=False)
    band = check_settling_band(float(o.get("settling_band", 0.02)))
    ctrl = get_controller(o["controller"])
    gains, _ = _gains(o, ctrl, prob)
    try:
        return simulate(o.get("experiment", "step"), ctrl, prob, gains=gains, linear=bool(o.get("linear")),
                        seed=o.get("seed"), progress=progress, settling_band=band)
    except BenchDiverged as exc:  # the command's own object for a run that diverged
        return json.dumps({"status": "diverged", "message": str(exc)})


def _identify(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    """The log's text is written to a file of a fixed name in a private folder: no user input names a path."""
    import tempfile
    from pathlib import Path

    from ..bench.identify import identify_file
    from ..errors import SeaTuneError

    prob, _ = _load(text, o, ideal=False)
    with tempfile.TemporaryDirectory(prefix="sea-tune-job-") as d:
        path = Path(d) / "log.csv"
        path.write_text(o["log"], encoding="utf-8")
        try:
            res = identify_file(path, o["kind"], torque_sigma=prob.sensors.torque, torque_limit=o.get("torque_limit"))
        except SeaTuneError as exc:  # the message names the log, not the private file
            raise type(exc)(str(exc).replace(str(path), "log")) from None
    return res


def _export(text: str, o: dict[str, Any], progress: Progress | None, scheduler: str | None) -> str:
    """The export's JSON document (``format = "json"``), or ``{"format": "c", "header": TEXT}`` for a C header."""
    c, refusals = export_text(text, o)
    if refusals and not o.get("force"):
        from ..errors import SeaTuneError

        raise SeaTuneError("refused: " + "; ".join(refusals) + " (force exports it anyway, with a warning)")
    return c if o.get("format", "c") == "json" else json.dumps({"format": "c", "header": c})


def export_text(text: str, o: Mapping[str, Any]) -> tuple[str, tuple[str, ...]]:
    """``(text, refusals)``: the firmware export of ``o["controller"]`` with ``o["gains"]`` (default: analytic)."""
    from ..bench.plant import BenchSettings
    from ..errors import ParameterError
    from ..export.api import export_controller
    from ..export.firmware import check_prefix
    from ..model.controllers import get_controller

    prefix = check_prefix(o.get("prefix") or "sea")
    prob, _ = _load(text, o, ideal=False)
    if prob.implementation is None:
        raise ParameterError("export needs the problem's [implementation] table (sample_hz, delay, filters, leak)")
    ctrl = get_controller(o["controller"])
    gains, status = _gains(o, ctrl, prob)
    if gains is None:
        from ..design.rules import analytic_gains

        gains = analytic_gains(ctrl, prob)
    s = BenchSettings.from_problem(prob)
    ex = export_controller(ctrl, prob, gains, fmt=o.get("format", "c"), cmsis=bool(o.get("cmsis")), prefix=prefix,
                           solve_status=status, force=bool(o.get("force")), adapt=s.adapt, adapt_b=s.adapt_b)
    return ex.text, ex.refusals


def _dumps(obj: Any) -> str:
    """``json.dumps(to_dict(), indent=2)``, as analyze prints its result."""
    return json.dumps(obj.to_dict(), indent=2)


def _dumps_safe(obj: Any) -> str:
    """The same with non-finite numbers made JSON-safe, as simulate and identify print theirs."""
    from .._io import json_safe

    return json.dumps(json_safe(obj.to_dict()), indent=2)


#: each kind's result object as the command prints it under --json
_TEXT: dict[str, Callable[[Any], str]] = {
    "analyze": _dumps, "solve": lambda r: r.to_json(), "pareto": lambda r: r.to_json(), "robust": lambda r: r.to_json(),
    "simulate": _dumps_safe, "identify": _dumps_safe,
}

_RUNNERS: dict[str, Callable[[str, dict[str, Any], Progress | None, str | None], Any]] = {
    "analyze": _analyze, "solve": _solve, "pareto": _pareto, "robust": _robust, "simulate": _simulate,
    "identify": _identify, "export": _export,
}
