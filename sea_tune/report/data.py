"""What a report draws: each design of a result as a :class:`Subject`, its summary beside its responses.

A result holds each design's summary (the JSON's figures) and its gains, not
its loop. A subject rebuilds the loop from exactly those gains on the same
model (:func:`sea_tune.closed_loop`) and asks it for its responses
(:meth:`~sea_tune.analysis.loops.Loop.response`, on the loop's own
:meth:`~sea_tune.analysis.loops.Loop.log_grid_hz`, the grid of ``analyze
--response N``): the curves are the functions the summary's figures were
computed from, and every mark a figure draws (bandwidth, minimum of Re Z,
margins, noise peaks) is read from the summary itself, never found again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..analysis.loops import FrequencyResponse, Loop
from ..analysis.summary import AnalysisResult, LoopSummary
from ..design.rules import closed_loop
from ..errors import ParameterError
from ..model.controllers import ControlLaw, closed_loop_polys, get_controller
from ..model.problem import Problem
from ..units import TWO_PI

#: points of every report's frequency grid (the loop's :meth:`log_grid_hz`)
GRID_POINTS = 400


@dataclass(frozen=True, eq=False)
class Subject:
    """One design drawn in a report.

    Attributes
    ----------
    label : str
        The legend's words, e.g. ``"cpid (tuned)"``.
    controller : str
    role : str
        ``"analytic"``, ``"tuned"`` or ``"reference"`` (a line style of :data:`.style.ROLES`).
    summary : LoopSummary
        The result's own figures for this design.
    response : FrequencyResponse
        H, Z and each sensor's noise sensitivity on the grid.
    loop_gain : ndarray
        The loop broken at the motor torque on the same grid (complex), for the Nyquist plot.
    sigmas : dict
        Each used sensor's noise standard deviation, in the sensor's unit.
    """

    label: str
    controller: str
    role: str
    summary: LoopSummary
    response: FrequencyResponse
    loop_gain: np.ndarray
    sigmas: dict[str, float] = field(default_factory=dict)
    #: the torque's response to a unit step of tau_d (:meth:`Loop.step`), on a grid to twice the summary's horizon
    step: Any = None

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.response.frequency_hz


@dataclass(frozen=True, eq=False)
class PlantLine:
    """The uncontrolled plant (motor torque = the desired torque, no feedback): its H and Z, a thin reference line."""

    frequency_hz: np.ndarray
    H: np.ndarray
    Z: np.ndarray


def loop_of(summary: LoopSummary, problem: Problem) -> Loop:
    """The loop a summary describes: its controller with its gains, on its model of ``problem``."""
    ctrl = get_controller(summary.name)
    try:
        gains = ctrl.gains_from_dict(summary.gains)
    except (KeyError, TypeError) as exc:
        raise ParameterError(f"the result's gains of {summary.name} cannot be read back ({exc}); "
                             "give the result as the API returned it") from None
    return closed_loop(ctrl, on_model(problem, summary.model), gains)


def on_model(problem: Problem, model: str) -> Problem:
    """``problem`` as the model a result names describes it: ``"ideal"`` drops its ``[implementation]`` table."""
    # a result records its model; the report rebuilds that model's loop, never asks which one it is
    return problem.ideal() if model == "ideal" else problem


def subject(summary: LoopSummary, problem: Problem, role: str = "analytic", label: str | None = None,
            points: int = GRID_POINTS) -> Subject:
    """The :class:`Subject` of one summary (see the module docstring)."""
    loop = loop_of(summary, problem)
    _check_same_loop(loop, summary, problem)
    f = loop.log_grid_hz(points)
    return Subject(
        label=label or summary.name,
        controller=summary.name,
        role=role,
        summary=summary,
        response=loop.response(f),
        loop_gain=np.asarray(loop.loop_gain(TWO_PI * f)),
        sigmas={s: problem.sensors.sigma(s) for s in loop.T},
        step=_step(loop, summary),
    )


def _step(loop: Loop, summary: LoopSummary) -> Any:
    """The step response to show: up to 1.5 times the settling time (or the horizon), 600 points; None if unstable."""
    info = summary.step or {}
    if not info.get("stable", False):
        return None
    ts = info.get("settling_time_ms")
    end_ms = 1.5 * ts if ts is not None and np.isfinite(ts) and ts > 0 else float(info.get("horizon_ms") or 100.0)
    return loop.step(np.linspace(0.0, end_ms * 1e-3, 600))


def _check_same_loop(loop: Loop, summary: LoopSummary, problem: Problem) -> None:
    """The rebuilt loop is the one the summary describes: its poles agree (a wrong problem moves them)."""
    got = sorted(((float(p.real), float(p.imag)) for p in loop.poles()), key=lambda p: (p[0], p[1]))
    want = [tuple(p) for p in summary.poles]
    scale = max([1.0] + [abs(complex(*p)) for p in want])
    if len(got) != len(want) or not np.allclose(np.array(got), np.array(want, float).reshape(-1, 2), rtol=1e-6, atol=1e-9 * scale):
        raise ParameterError(f"the result's {summary.name} was not computed on problem {problem.name!r} as given (its "
                             "closed-loop poles differ): pass the problem the result was computed on")


def plant_line(problem: Problem, frequency_hz: np.ndarray) -> PlantLine:
    """H and Z of the plant with no controller: the law ``tau_m = tau_d`` (L = Lf = Nd = 1, no feedback)."""
    p = problem.plant
    polys = closed_loop_polys(ControlLaw(L=[1], Lf=[1], Nd=[1], Nt=[0], Nq=[0], Na=[0]), p.inertia, p.damping, p.stiffness)
    s = 1j * TWO_PI * np.asarray(frequency_hz, float)
    ev = lambda c: np.polyval(np.asarray(c, float)[::-1], s)  # noqa: E731  ascending coefficients
    return PlantLine(np.asarray(frequency_hz, float), ev(polys.h_num) / ev(polys.h_den), ev(polys.z_num) / ev(polys.char))


def analysis_subjects(result: AnalysisResult, problem: Problem, points: int = GRID_POINTS) -> list[Subject]:
    """Every controller of an analysis, with its analytic (or reference) gains."""
    return [subject(s, problem, "analytic", points=points) for s in result.controllers]


def tuning_subjects(result: Any, problem: Problem, points: int = GRID_POINTS) -> list[Subject]:
    """A tuning's tuned design and its reference (:class:`~sea_tune.tuning.result.TuneResult`); a failed one's best point."""
    out = []
    if result.report is not None:
        out.append(subject(result.report, problem, "tuned", f"{result.controller} (tuned, {result.status})", points))
    if result.reference is not None:
        out.append(subject(result.reference, problem, "reference", f"{result.reference.name} (reference)", points))
    return out


def varied_problem(problem: Problem, errors: dict[str, float]) -> Problem:
    """``problem`` with each plant parameter scaled by ``1 + errors[name]`` (a robustness study's plant)."""
    p = problem.plant
    plant = replace(p, **{k: getattr(p, k) * (1.0 + float(e)) for k, e in errors.items()})
    return replace(problem, plant=plant)


def finite(x: Any) -> bool:
    """A real, finite number (a summary's None and nan mean "not there")."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True, eq=False)
class ReportData:
    """Everything the figures of one result read: its designs, the plant's line, the result and its problem.

    Attributes
    ----------
    kind : str
        ``"analysis"``, ``"tuning"``, ``"front"``, ``"robust"`` or ``"simulation"``.
    result : object
        The result itself (the tables and marks read it).
    problem : Problem
    subjects : list of Subject
        The designs drawn on the frequency-response figures (empty for a front or a simulation).
    plant : PlantLine or None
    target_bandwidth_hz : float or None
        The bandwidth the designs aim at (the tuning spec's, else the problem's target), Hz.
    gains : Gains or None
        A simulation's gains (None: the analytic tuning, as :func:`~sea_tune.bench.experiments.simulate` defaults to).
    """

    kind: str
    result: Any
    problem: Problem
    subjects: list[Subject] = field(default_factory=list)
    plant: PlantLine | None = None
    target_bandwidth_hz: float | None = None
    gains: Any = None
