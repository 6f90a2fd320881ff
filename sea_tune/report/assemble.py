"""A result made a :class:`~.document.Report`: the registry of figure builders, and what each kind of result gets.

Every figure is a :class:`FigureBuilder` in :data:`FIGURES`, which names the
kinds of result it draws (``"analysis"``, ``"tuning"``, ``"front"``,
``"robust"``, ``"simulation"``). A new figure is one :func:`register` call:
the step response (issue 18), for instance, is
``register(FigureBuilder("step", "Step response", ("analysis", "tuning"), draw_step, caption))``
with ``draw_step(data: ReportData) -> Figure | None``; reports, the CLI's
``--report`` and the gallery then draw it with no other change.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..analysis.summary import AnalysisResult
from ..errors import ParameterError
from ..model.problem import Problem, default_problem
from . import frequency, studies, tables
from .data import GRID_POINTS, ReportData, analysis_subjects, plant_line, subject, tuning_subjects
from .document import FigureEntry, Report


@dataclass(frozen=True)
class FigureBuilder:
    """One figure a report can hold.

    Attributes
    ----------
    name : str
        The file stem (``DIR/NAME.svg``) and the HTML anchor.
    title : str
    kinds : tuple of str
        The kinds of result it is drawn for.
    draw : callable
        ``draw(data: ReportData) -> matplotlib Figure or None`` (None: nothing to draw for this result).
    caption : str
    """

    name: str
    title: str
    kinds: tuple[str, ...]
    draw: Callable[[ReportData], Any]
    caption: str = ""


#: every figure, in the order a report shows them
FIGURES: dict[str, FigureBuilder] = {}


def register(builder: FigureBuilder) -> FigureBuilder:
    """Add (or replace) a figure of the reports; returns it."""
    FIGURES[builder.name] = builder
    return builder


_LOOP_KINDS = ("analysis", "tuning")
for _b in (
    FigureBuilder("bode", "Torque transfer", _LOOP_KINDS, frequency.bode_figure,
                  "|H| and its phase; the dashed line is the target bandwidth, the dash-dot one -3 dB, and the circles each "
                  "design's bandwidth as its result states it. The dotted grey line is the plant with no control."),
    FigureBuilder("impedance", "Apparent impedance", _LOOP_KINDS, frequency.impedance_figure,
                  "|Z| and its phase. Phases beyond +-90 deg (shaded red) are not passive; the green band is the band the "
                  "passivity certificate covers. The dotted grey line is the plant with no control."),
    FigureBuilder("re_z", "Re Z on the certified band", _LOOP_KINDS, frequency.re_z_figure,
                  "Re Z on a linear frequency axis; triangles mark each design's proved minimum of Re Z, vertical dotted "
                  "lines the first frequency above the band where Re Z < 0."),
    FigureBuilder("noise", "Noise spectra per sensor", _LOOP_KINDS, frequency.noise_figure,
                  "The torque each sensor's white noise makes, |T_s| sigma_s (the quantity of noise_asd_peak); triangles "
                  "mark each result's peak."),
    FigureBuilder("nyquist", "Nyquist plot and margins", _LOOP_KINDS, frequency.nyquist_figure,
                  "The loop broken at the motor torque. Squares: -1/gain margin on the real axis. Arcs: from the gain "
                  "crossover to -1 along |L| = 1, the phase margin; the delay margin is that angle over the crossover "
                  "frequency (legend)."),
    FigureBuilder("step", "Step response", _LOOP_KINDS, frequency.step_figure,
                  "The spring torque's response to a unit step of the desired torque, on the model in use (between "
                  "samples too, under the held, delayed command); the figures are the summary's step figures."),
    FigureBuilder("fronts", "Trade-off fronts", ("front",), studies.fronts_figure,
                  "Each controller's certified points (filled: non-dominated, hollow: dominated); each marker links to its "
                  "row of the table of points, with its gains and certificate."),
    FigureBuilder("spread", "Bandwidth and peak over the plants", ("robust",), studies.spread_figure,
                  "Every plant of the study; the nominal plant is the diamond, the shaded span the result's spread."),
    FigureBuilder("worst_impedance", "Impedance of the worst plant", ("robust",), studies.worst_impedance_figure,
                  "|Z| and Re Z of the nominal plant and of the plant with the smallest min Re Z."),
    FigureBuilder("identification", "Identified points against the model", ("simulation",), studies.identification_figure,
                  "The points identified on the bench against the model's response (line); crosses are saturated."),
    FigureBuilder("traces", "Time traces", ("simulation",), studies.traces_figure,
                  "The torques of the run, desired and measured (a long run as its min/max envelope: every extreme kept)."),
    FigureBuilder("impact", "Impact trajectory", ("simulation",), studies.impact_figure,
                  "Output velocity and torques of the impact run."),
):
    register(_b)


def _problem(problem: Problem | None) -> Problem:
    return default_problem() if problem is None else problem


def report_data(result: Any, problem: Problem | None = None, gains: Any = None, points: int = GRID_POINTS) -> ReportData:
    """What the figures of ``result`` read (see :class:`~.data.ReportData`); ``problem`` default: the built-in one.

    ``result``: an :class:`~sea_tune.analysis.summary.AnalysisResult`, a
    :class:`~sea_tune.tuning.result.TuneResult` (or a list of them), a
    :class:`~sea_tune.analysis.summary.LoopSummary` (or a list), a
    :class:`~sea_tune.fronts.result.Front`, a
    :class:`~sea_tune.fronts.robust.RobustnessReport` or a
    :class:`~sea_tune.bench.experiments.Simulation`.
    """
    if isinstance(result, ReportData):
        return result
    prob = _problem(problem)
    kind = kind_of(result)
    if kind == "analysis":
        subs = analysis_subjects(result, prob, points) if isinstance(result, AnalysisResult) else \
            [subject(s, prob, points=points) for s in (result if isinstance(result, Sequence) else [result])]
    elif kind == "tuning":
        subs = [s for r in (result if isinstance(result, list) else [result]) for s in tuning_subjects(r, prob, points)]
    else:
        subs = []
    plant = plant_line(prob, subs[0].frequency_hz) if subs else None
    return ReportData(kind, result, prob, subs, plant, _target(result, prob), gains)


def kind_of(result: Any) -> str:
    """The kind of a result, as :attr:`FigureBuilder.kinds` names it; a user error for anything else."""
    first = result[0] if isinstance(result, (list, tuple)) and result else result
    name = type(first).__name__
    kinds = {"AnalysisResult": "analysis", "LoopSummary": "analysis", "TuneResult": "tuning", "Front": "front",
             "RobustnessReport": "robust", "Simulation": "simulation"}
    if name not in kinds or (first is not result and name not in ("TuneResult", "LoopSummary")):
        raise ParameterError(f"cannot report on {name}: give the result of analyze, solve, front, robustness or simulate "
                             "(or a list of solve results)")
    return kinds[name]


def _target(result: Any, prob: Problem) -> float:
    first = result[0] if isinstance(result, list) and result else result
    spec = getattr(first, "spec", None) or {}
    bw = spec.get("bandwidth_hz") if isinstance(spec, dict) else None
    return float(bw) if isinstance(bw, (int, float)) and bw > 0 else prob.target.bandwidth_hz


_TABLES = {"analysis": tables.analysis_tables, "tuning": tables.tuning_tables, "front": tables.front_tables,
           "robust": tables.robust_tables, "simulation": tables.simulation_tables}


def build_report(result: Any, problem: Problem | None = None, *, gains: Any = None, title: str = "",
                 command: str = "", points: int = GRID_POINTS) -> Report:
    """The :class:`~.document.Report` of a result: every registered figure of its kind, and its tables.

    ``problem``: the one the result was computed on (default the built-in one); ``gains``: a simulation's
    (default the analytic tuning, as :func:`~sea_tune.bench.experiments.simulate`'s); ``command``: the command line, for the metadata;
    ``points``: of each frequency grid (the loop's :meth:`~sea_tune.analysis.loops.Loop.log_grid_hz`).
    """
    data = report_data(result, problem, gains, points)
    figures = []
    for b in FIGURES.values():
        if data.kind in b.kinds and (data.subjects or data.kind not in _LOOP_KINDS):  # a tuning with no gains: tables only
            fig = b.draw(data)
            if fig is not None:
                figures.append(FigureEntry(b.name, b.title, b.caption, fig))
    meta = {"result": data.kind, "problem": data.problem.name, "model": _model(data), "sea_tune": _version()}
    if command:
        meta = {"command": command, **meta}
    if data.kind in _LOOP_KINDS:
        meta["target bandwidth (Hz)"] = f"{data.target_bandwidth_hz:g}"
    return Report(title or f"sea_tune report: {data.kind} on {data.problem.name}", meta, tuple(figures),
                  tuple(_TABLES[data.kind](data)))


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sea_tune")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


def _model(data: ReportData) -> str:
    if data.subjects:
        return data.subjects[0].summary.model
    return str(getattr(data.result, "model", "implementation" if data.problem.implementation is not None else "ideal"))


def figure(name: str, result: Any, problem: Problem | None = None) -> Any:
    """The matplotlib Figure ``name`` of :data:`FIGURES` for ``result`` (see :func:`report_data`)."""
    if name not in FIGURES:
        raise ParameterError(f"unknown figure {name!r}; valid are {sorted(FIGURES)}")
    data = report_data(result, problem)
    b = FIGURES[name]
    if data.kind not in b.kinds:
        raise ParameterError(f"the figure {name!r} draws {' and '.join(b.kinds)} results, not this {data.kind} result")
    fig = b.draw(data)
    if fig is None:
        raise ParameterError(f"the figure {name!r} has nothing to draw for this {data.kind} result")
    return fig
