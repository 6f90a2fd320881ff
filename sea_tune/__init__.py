"""sea_tune: design, tune and compare certified-passive SEA torque controllers.

The public API:

* :func:`load_problem`, :func:`default_problem`, :class:`Problem`
* :data:`CONTROLLERS`, :func:`get_controller` and the gains types
* :func:`closed_loop` (a :class:`Loop`, whose ``response()`` is a :class:`FrequencyResponse`),
  :func:`analytic_gains`, :func:`analyze`, :func:`summarize` (a :class:`LoopSummary`)
* :func:`certify`, :func:`certify_controller`, :func:`alpha_max`
* :func:`solve`, :class:`TuneSpec`, :class:`TuneResult`, :class:`Status` (the optimisation tuner)
* :func:`front`, :class:`FrontSpec`, :class:`Front` (trade-off fronts), :func:`robustness`, :class:`RobustnessReport`

The package is layered, imports going only down (``tests/test_layers.py``):
``errors, status, units, _validate, _io`` (L0) < ``exact`` < ``model`` <
``analysis`` < ``design`` < ``tuning`` < ``fronts``, ``bench``, ``export`` < ``report`` < ``cli``. The names load on first use;
then numpy and gmpy2, never python-control, casadi, cvxpy or matplotlib,
each of which is imported where it is used.
"""

from __future__ import annotations

import importlib

#: Where each public name lives. The API is loaded on first use (PEP 562), so
#: that ``import sea_tune.cli.main`` costs almost nothing and the command can
#: install its Ctrl-C and SIGTERM handlers before numpy and the rest load.
_EXPORTS: dict[str, str] = {
    "alpha_max": "analysis.alpha",
    "ClosedLoop": "analysis.loops",
    "FrequencyResponse": "analysis.loops",
    "Loop": "analysis.loops",
    "PassivityVerdict": "analysis.loops",
    "Rational": "analysis.loops",
    "certify_controller": "analysis.loops",
    "AnalysisResult": "analysis.summary",
    "LoopSummary": "analysis.summary",
    "summarize": "analysis.summary",
    "analyze": "design.analyze",
    "analytic_gains": "design.rules",
    "closed_loop": "design.rules",
    "ParameterError": "errors",
    "Front": "fronts.result",
    "FrontSpec": "fronts.spec",
    "front": "fronts.run",
    "RobustnessReport": "fronts.robust",
    "robustness": "fronts.robust",
    "PhysicalLimitError": "errors",
    "ProblemFileError": "errors",
    "SeaTuneError": "errors",
    "UnattainableTargetError": "errors",
    "UnknownControllerError": "errors",
    "PassivityCertificate": "exact.passivity",
    "certify": "exact.passivity",
    "CONTROLLERS": "model.controllers",
    "PAPER_CONTROLLERS": "model.controllers",
    "Controller": "model.controllers",
    "get_controller": "model.controllers",
    "AddonGains": "model.gains",
    "CPIDGains": "model.gains",
    "FSFmGains": "model.gains",
    "Gains": "model.gains",
    "MRACGains": "model.gains",
    "TorqueFeedbackGains": "model.gains",
    "Plant": "model.plant",
    "Sensors": "model.plant",
    "AddonSpec": "model.problem",
    "AnalysisSettings": "model.problem",
    "Problem": "model.problem",
    "Target": "model.problem",
    "default_problem": "model.problem",
    "load_problem": "model.problem",
    "STATUSES": "status",
    "Status": "status",
    "TuneResult": "tuning.result",
    "solve": "tuning.solve",
    "TuneSpec": "tuning.spec",
}

#: public names that are another public name: the summary's names before issue 14
_ALIASES: dict[str, str] = {"ControllerReport": "LoopSummary"}

#: public names that are a subpackage itself: ``report`` (reports and figures), callable: ``report(result, DIR)`` writes one
_SUBPACKAGES = ("report",)


def __getattr__(name: str) -> object:  # no typing import: it would cost the CLI's start-up 8 ms
    if name in _SUBPACKAGES:  # importing it binds it here, as any subpackage
        return importlib.import_module(f".{name}", __name__)
    module = _EXPORTS.get(_ALIASES.get(name, name))
    if module is None:
        raise AttributeError(f"module 'sea_tune' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), _ALIASES.get(name, name))
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__version__ = "0.1.0"

__all__ = sorted([*_EXPORTS, *_ALIASES, *_SUBPACKAGES])
