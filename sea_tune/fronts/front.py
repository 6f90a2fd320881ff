"""Trade-off fronts: every point tuned by the certified tuner, compared across controllers.

**Method: epsilon-constraint over the tuner.** The tuner minimises the
apparent impedance (``impedance_db``) subject to certified bounds; a front
sweeps one of those bounds, the epsilon, and re-tunes at each value. Every
point is then a :class:`~sea_tune.tuning.result.TuneResult` with its exact
certificate, and a failed point is kept with its status.

* A metric the tuner bounds directly (``noise_asd_peak:SENSOR``,
  ``bandwidth_hz``, ``peak_db``, ``tracking_error``, ``delay_margin_ms``)
  is swept as that bound, over ``FrontSpec.x_range`` or a default range.
* ``noise_rms`` is swept as ``tune.noise_rms_max``, the tuner's bound on
  the total RMS noise torque (every sensor's noise-ASD budget lifted),
  between two anchors solved first: the *loud* anchor, the lowest
  impedance with no noise bound, and the *quiet* anchor, the lowest noise
  penalty (``noise_weight`` large). The quiet anchor meets every bound of
  the sweep, so every point is feasible, and the loud one the loosest. The
  quiet anchor minimises the penalty (the noise PSD averaged over
  log-frequency), not the RMS itself, so designs a little quieter in RMS
  than the front's quiet end can exist.

**Weighted sum** (``FrontSpec.method = "weighted"``), for comparison:
sweeps ``tune.noise_weight`` with the noise budgets lifted. It reaches only
the convex hull of the front (a point in a concave stretch minimises no
weighted sum), spaces its points by the weight rather than along the front,
and its penalty is the noise PSD averaged over log-frequency, not the RMS.

**Schedule.** The points are ordered from the tightest bound to the loosest
and cut into ``FrontSpec.chains`` chains (a fixed number, whatever the
executor). Each chain runs from its loosest bound to its tightest: its
first point is solved cold and from the loud anchor, the better kept (the
loosest of all, which the loud anchor meets, from the anchor alone), and
each next one starts from the point before (that one start only). Then
every point that a certified design known to meet its bound beats (a
tighter point's; on a noise path any design within its budgets), or that
failed, is re-solved from the best of them (``repair_rounds``). Every task's input comes from results only, so the front
is the same, bit for bit but for wall times, on any executor.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _validate as v
from .._io import json_safe, write_atomic
from ..errors import ParameterError, SeaTuneError
from ..model.controllers import Controller, get_controller
from ..model.problem import Problem, load_problem
from ..status import Status
from ..tuning.result import TuneResult
from ..tuning.spec import TuneSpec, spec_from_problem
from .executors import SerialExecutor, Task, crash_record, run_graph
from .metrics import Metric, get_metric, report_metrics, tracking_error

if TYPE_CHECKING:
    from ..tuning.formulation import Resolved

METHODS = ("epsilon", "weighted")
#: the designs drawn beside each front
REFERENCES = {"analytic": "the paper's analytic tuning", "reference": "the tuner's reference design"}
#: a noise budget "lifted": the largest the spec accepts (tune.noise_asd_max, N m)
NO_BUDGET = v.LIMITS["torque_asd"].high
#: relative room above an anchor's measured ASD peak in the path's budgets (the tuner proves them exactly)
BUDGET_RTOL = 1e-5
#: wall-clock fields of results: the only ones that differ between two runs of the same front
WALL_TIME_KEYS = frozenset({"solve_time_s", "build_s", "solve_s", "wall_s"})


@dataclass(frozen=True)
class FrontSpec:
    """Everything about a front but the problem, the controllers, the axes and the number of points.

    Parameters
    ----------
    method : {"epsilon", "weighted"}
        Epsilon-constraint over the tuner's bounds (default), or weighted sums
        of impedance and the noise penalty (``tune.noise_weight``), for comparison.
    x_range : (float, float), optional
        Range of the swept bound, in its metric's unit, for a metric the tuner
        bounds directly. Default: ``bandwidth_hz`` 0.5 to 1.5 times the
        target; ``peak_db`` and ``tracking_error`` from half the reference
        design's value to the value with the bound lifted; ``delay_margin_ms``
        from the lifted value to twice it. ``noise_rms`` runs between its anchors.
    weights : (float, float)
        Weighted sum: the range of ``noise_weight`` (log-spaced).
    quiet_weight : float
        ``noise_weight`` of the quiet anchor of a noise front.
    chains : int
        Number of warm-started chains the points are cut into. Fixed whatever
        the executor, so that the front does not depend on it.
    warm_multistart : int
        ``tune.multistart`` of a warm-started point (a chain's first point and
        the anchors use the spec's).
    repair_rounds : int
        Rounds of re-solving each point that a tighter point beats, from the
        best such point (0: none).
    vary_seed : bool
        Point ``k`` draws its random starts with ``seed + k``, so that the
        sweep tries more starts than one solve does and the repairs pass the
        best design found on to every looser bound.
    """

    method: str = "epsilon"
    x_range: tuple[float, float] | None = None
    weights: tuple[float, float] = (1e-2, 1e3)
    quiet_weight: float = 1e3
    chains: int = 4
    warm_multistart: int = 1
    repair_rounds: int = 2
    vary_seed: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ParameterError(f"front method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.x_range is not None:
            lo, hi = (v.real("x_range", x) for x in _pair("x_range", self.x_range))
            if not lo < hi:
                raise ParameterError(f"x_range must be (low, high) with low < high, got {list(self.x_range)!r}")
            object.__setattr__(self, "x_range", (lo, hi))
        lo, hi = (v.positive("weights", x, limit="weight") for x in _pair("weights", self.weights))
        if not lo < hi:
            raise ParameterError(f"weights must be (low, high) with 0 < low < high, got {list(self.weights)!r}")
        object.__setattr__(self, "weights", (lo, hi))
        object.__setattr__(self, "quiet_weight", v.positive("quiet_weight", self.quiet_weight, limit="weight"))
        for name, lim in (("chains", 1000), ("warm_multistart", v.LIMITS["multistart"].high)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int) or not 1 <= val <= lim:
                raise ParameterError(f"{name} must be a whole number from 1 to {lim:g}, got {val!r}")
        if isinstance(self.repair_rounds, bool) or not isinstance(self.repair_rounds, int) or not 0 <= self.repair_rounds <= 100:
            raise ParameterError(f"repair_rounds must be a whole number from 0 to 100, got {self.repair_rounds!r}")
        if not isinstance(self.vary_seed, bool):
            raise ParameterError(f"vary_seed must be true or false, got {self.vary_seed!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "x_range": None if self.x_range is None else list(self.x_range),
                "weights": list(self.weights), "quiet_weight": self.quiet_weight, "chains": self.chains,
                "warm_multistart": self.warm_multistart, "repair_rounds": self.repair_rounds, "vary_seed": self.vary_seed}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FrontSpec:
        return cls(**{k: tuple(x) if isinstance(x, list) else x for k, x in d.items()})


def _pair(name: str, x: Any) -> tuple[Any, Any]:
    if isinstance(x, (str, bytes)) or not isinstance(x, Sequence) or len(x) != 2:
        raise ParameterError(f"{name} must be a pair (low, high), got {x!r}")
    return x[0], x[1]


# ------------------------------------------------------------------- points


@dataclass(frozen=True)
class FrontPoint:
    """One point of a front: a tuning, its metrics and its place on the front.

    Attributes
    ----------
    controller : str
    x, y : float or None
        The front's two metrics (None when the point has no gains).
    status : Status
        The tuner's status; only ``optimal`` points are certified.
    epsilon : float
        The swept parameter: the bound (in its metric's unit), the path
        position ``t`` of a noise front, or the noise weight.
    bound : dict
        The spec fields this point set, e.g. ``{"noise_asd_max": {...}}``.
    metrics : dict
        Every metric of :mod:`sea_tune.fronts.metrics` for this point.
    result : TuneResult or None
        The whole tuning, certificate included (None if the point crashed).
    dominated : bool
        A certified point of the same controller is at least as good in both
        metrics and better in one.
    role : str
        ``"point"``, or ``"anchor:loud"`` / ``"anchor:quiet"`` for a noise front's anchors.
    repaired : bool
        Re-solved from a tighter point that beat it.
    message : str
    """

    controller: str
    x: float | None
    y: float | None
    status: Status
    epsilon: float
    bound: dict[str, Any]
    metrics: dict[str, float]
    result: TuneResult | None
    dominated: bool = False
    role: str = "point"
    repaired: bool = False
    message: str = ""

    @property
    def certified(self) -> bool:
        """True for a certified (``optimal``) tuning."""
        return self.status == Status.OPTIMAL and self.x is not None and self.y is not None

    @property
    def gains(self) -> dict[str, float] | None:
        return None if self.result is None or self.result.gains is None else self.result.gains.as_dict()

    @property
    def passive(self) -> bool | None:
        rep = None if self.result is None else self.result.report
        return None if rep is None else bool(rep.passive)

    def to_dict(self) -> dict[str, Any]:
        return json_safe({
            "x": self.x, "y": self.y, "gains": self.gains, "passive": self.passive, "status": str(self.status),
            "certified": self.certified, "dominated": self.dominated, "epsilon": self.epsilon, "bound": self.bound,
            "role": self.role, "repaired": self.repaired, "metrics": self.metrics, "message": self.message,
            "result": None if self.result is None else self.result.to_dict(),
        })

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], controller: str) -> FrontPoint:
        res = None if d.get("result") is None else TuneResult.from_dict(d["result"])
        nan = lambda x: math.nan if x is None else x  # noqa: E731  JSON null is a non-finite float
        return cls(controller, d.get("x"), d.get("y"), Status(d["status"]), nan(d.get("epsilon")), dict(d.get("bound") or {}),
                   {k: nan(x) for k, x in (d.get("metrics") or {}).items()}, res, bool(d.get("dominated")),
                   d.get("role", "point"), bool(d.get("repaired")), d.get("message", ""))


@dataclass(frozen=True)
class ReferencePoint:
    """A design drawn beside a front: the paper's analytic tuning, or the tuner's reference design."""

    controller: str
    label: str
    gains: dict[str, float]
    metrics: dict[str, float]
    passive: bool
    stable: bool

    def to_dict(self) -> dict[str, Any]:
        return json_safe({"controller": self.controller, "label": self.label, "gains": self.gains,
                          "metrics": self.metrics, "passive": self.passive, "stable": self.stable})

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ReferencePoint:
        return cls(d["controller"], d["label"], dict(d["gains"]),
                   {k: math.nan if x is None else x for k, x in d["metrics"].items()}, bool(d["passive"]), bool(d["stable"]))


@dataclass(frozen=True)
class Curve:
    """The front of one controller.

    Attributes
    ----------
    controller : str
    points : tuple of FrontPoint
        In sweep order, tightest bound first; failed points included.
    anchors : tuple of FrontPoint
        A noise front's loud and quiet anchors (not front points themselves).
    references : tuple of ReferencePoint
    """

    controller: str
    points: tuple[FrontPoint, ...]
    anchors: tuple[FrontPoint, ...] = ()
    references: tuple[ReferencePoint, ...] = ()

    def nondominated(self) -> list[FrontPoint]:
        """The certified points that no other certified point dominates, by x."""
        return sorted((p for p in self.points if p.certified and not p.dominated), key=lambda p: (p.x, p.y))

    def to_dict(self, x: str, y: str) -> dict[str, Any]:
        return {"controller": self.controller, "x": x, "y": y, "points": [p.to_dict() for p in self.points],
                "anchors": [p.to_dict() for p in self.anchors], "references": [r.to_dict() for r in self.references]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Curve:
        c = d["controller"]
        return cls(c, tuple(FrontPoint.from_dict(p, c) for p in d["points"]),
                   tuple(FrontPoint.from_dict(p, c) for p in d.get("anchors", [])),
                   tuple(ReferencePoint.from_dict(r) for r in d.get("references", [])))


@dataclass(frozen=True)
class Front:
    """Trade-off fronts of one or more controllers in two metrics, every point a certified tuning.

    Attributes
    ----------
    x, y : str
        Metric names (:mod:`sea_tune.fronts.metrics`).
    curves : tuple of Curve
        One per controller, in the order asked.
    problem : str
    model : str
        ``"ideal"`` or ``"implementation"``.
    method : str
    settings : dict
        The :class:`FrontSpec` and the base tuning spec.
    """

    x: str
    y: str
    curves: tuple[Curve, ...]
    problem: str = ""
    model: str = "ideal"
    method: str = "epsilon"
    settings: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, controller: str) -> Curve:
        for c in self.curves:
            if c.controller == controller:
                return c
        raise KeyError(f"no front of {controller!r}; the front has {[c.controller for c in self.curves]}")

    @property
    def points(self) -> list[FrontPoint]:
        """Every sweep point of every controller."""
        return [p for c in self.curves for p in c.points]

    def nondominated(self, controller: str | None = None) -> list[FrontPoint]:
        """Certified non-dominated points of one controller, or of all together (the best of each region), by x."""
        if controller is not None:
            return self[controller].nondominated()
        pts = [p for c in self.curves for p in c.nondominated()]
        keep = _nondominated_mask([_minimised(self.x, self.y, p.x, p.y) for p in pts], _tols(self.x, self.y))
        return sorted((p for p, k in zip(pts, keep) if k), key=lambda p: (p.x, p.y))

    def hypervolume(self, ref: tuple[float, float], controller: str | None = None) -> float:
        """Area dominated by the non-dominated points and bounded by ``ref`` (exact, 2-D), in x-unit times y-unit.

        A higher-is-better metric counts from ``ref`` upwards. Points not
        strictly better than ``ref`` in both metrics add nothing.
        """
        rx, ry = _minimised(self.x, self.y, *ref)
        pts = sorted(q for q in (_minimised(self.x, self.y, p.x, p.y) for p in self.nondominated(controller)) if q[0] < rx and q[1] < ry)
        area, y_prev = 0.0, ry
        for qx, qy in pts:  # by x: each point adds the strip from its y to the lowest y so far
            if qy < y_prev:
                area += (rx - qx) * (y_prev - qy)
                y_prev = qy
        return float(area)

    def to_dict(self, *, wall_times: bool = True) -> dict[str, Any]:
        """JSON-ready; ``wall_times=False`` drops the wall-clock fields (what two runs may differ in)."""
        d = {"problem": self.problem, "model": self.model, "x": self.x, "y": self.y, "method": self.method,
             "settings": self.settings, "fronts": [c.to_dict(self.x, self.y) for c in self.curves]}
        return d if wall_times else _drop_keys(d, WALL_TIME_KEYS)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Front:
        return cls(d["x"], d["y"], tuple(Curve.from_dict(c) for c in d["fronts"]), d.get("problem", ""),
                   d.get("model", "ideal"), d.get("method", "epsilon"), dict(d.get("settings", {})))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def write(self, path: str | Path, *, field: str = "path") -> Path:
        """Write the JSON atomically (see :func:`sea_tune._io.write_atomic`); returns the file written."""
        return write_atomic(path, self.to_json() + "\n", field)


def _drop_keys(x: Any, keys: frozenset[str]) -> Any:
    if isinstance(x, dict):
        return {k: _drop_keys(val, keys) for k, val in x.items() if k not in keys}
    if isinstance(x, list):
        return [_drop_keys(val, keys) for val in x]
    return x


def _minimised(x: str, y: str, xv: float, yv: float) -> tuple[float, float]:
    return get_metric(x).sign * xv, get_metric(y).sign * yv


#: two values of the tuner's objective closer than this are one design, (relative, absolute dB): its optimum
#: is found to about 1e-7 dB, so differences below are where the solver stopped, not the design
SAME_OBJECTIVE = (1e-6, 1e-6)
#: the same for the other metrics, which are measured to about 1e-9 relative (quadrature, root polishing)
SAME_METRIC = (1e-9, 0.0)
Tol = tuple[float, float]


def _tols(x: str, y: str) -> tuple[Tol, Tol]:
    return (SAME_OBJECTIVE if get_metric(x).bound is None else SAME_METRIC,
            SAME_OBJECTIVE if get_metric(y).bound is None else SAME_METRIC)


def _beats(c: float, a: float, tol: Tol) -> bool:
    """``c`` is lower than ``a`` by more than ``tol = (relative, absolute)``."""
    return c < a - max(tol[0] * abs(a), tol[1])


def dominates(p: tuple[float, float], q: tuple[float, float], tols: tuple[Tol, Tol] = (SAME_METRIC, SAME_OBJECTIVE)) -> bool:
    """``p`` is no worse than ``q`` in both (minimised) metrics and better in one, beyond each metric's accuracy.

    Two tunings closer than that in a metric are equal in it (``tols``: the
    objective's :data:`SAME_OBJECTIVE`, the others' :data:`SAME_METRIC`).
    """
    return (not _beats(q[0], p[0], tols[0]) and not _beats(q[1], p[1], tols[1])
            and (_beats(p[0], q[0], tols[0]) or _beats(p[1], q[1], tols[1])))


def _nondominated_mask(pts: Sequence[tuple[float, float]], tols: tuple[Tol, Tol] = (SAME_METRIC, SAME_OBJECTIVE)) -> list[bool]:
    """True where no other point dominates (minimisation, :func:`dominates`)."""
    return [not any(j != i and dominates(q, p, tols) for j, q in enumerate(pts)) for i, p in enumerate(pts)]


# -------------------------------------------------------------- worker tasks


def solve_task(arg: Mapping[str, Any]) -> dict[str, Any]:
    """One tuning (runs on a worker): ``{"result": TuneResult dict, "metrics": {...}}``, or a failure record.

    A user error of this point's targets (a bandwidth the reference cannot
    reach, say) is ``{"user_error": ...}``; anything else that raises is a
    :func:`~sea_tune.fronts.executors.crash_record`.
    """
    from ..design.rules import closed_loop
    from ..tuning.solve import solve

    try:
        spec = arg["spec"]
        res = solve(arg["problem"], arg["controller"], spec, warm_start=arg.get("warm"), warm_cuts=arg.get("warm_cuts"),
                    start_part=arg.get("start_part"))
        if res.status != Status.OPTIMAL and spec.method == "auto" and res.solver.get("method", "").startswith("convex"):
            # the convex alpha path can stall on a tight noise budget that the NLP certifies: try it
            again = solve(arg["problem"], arg["controller"], replace(spec, method="nlp"), warm_start=arg.get("warm"),
                          warm_cuts=arg.get("warm_cuts"), start_part=arg.get("start_part"))
            if again.status == Status.OPTIMAL:
                res = replace(again, message=again.message + f" (the convex path ended {res.status}; solved with the NLP)")
        metrics = {}
        if res.report is not None:
            metrics = report_metrics(res.report, res.objective_parts)
            loop = closed_loop(arg["controller"], arg["problem"], res.gains)
            metrics["tracking_error"] = tracking_error(loop, arg["spec"].tracking_band_hz)
        return {"result": res.to_dict(), "metrics": metrics}
    except SeaTuneError as exc:
        return {"user_error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a crash is this point's solver_error; the sweep goes on
        return crash_record(exc)


def design_task(arg: Mapping[str, Any]) -> dict[str, Any]:
    """Metrics of one fixed design (the analytic tuning, the reference design); runs on a worker."""
    from ..analysis.metrics import impedance_db_mean
    from ..analysis.summary import summarize
    from ..design.reference import reference_design
    from ..design.rules import analytic_gains, closed_loop
    from ..tuning.formulation import scenarios_of

    prob, ctrl, spec = arg["problem"], get_controller(arg["controller"]), arg["spec"]
    try:
        if arg["which"] == "analytic":
            g = analytic_gains(ctrl, prob)
        else:
            target = spec.bandwidth_hz if spec.bandwidth_hz is not None else prob.target.bandwidth_hz
            target = math.sqrt(target[0] * target[1]) if isinstance(target, tuple) else target
            g, _ = reference_design(ctrl, prob, target if spec.budgets == "reference" else None,
                                    [sc.problem for sc in scenarios_of(prob, spec)[1:]])
        loop = closed_loop(ctrl, prob, g)
        rep = summarize(loop, prob)
        metrics = report_metrics(rep, {"impedance_db": impedance_db_mean(loop.Z, spec.impedance_band_hz or prob.analysis.impedance_band_hz)})
        metrics["tracking_error"] = tracking_error(loop, spec.tracking_band_hz)
        return {"gains": g.as_dict(), "metrics": metrics, "passive": rep.passive, "stable": rep.stable}
    except SeaTuneError as exc:
        return {"user_error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a reference that cannot be drawn is left out, not fatal
        return crash_record(exc)


# -------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class _Axes:
    x: Metric
    y: Metric
    swept: Metric  # the bounded one; the other is the tuner's objective


def _axes(x: str, y: str, method: str) -> _Axes:
    xm, ym = get_metric(x, "x"), get_metric(y, "y")
    if xm.name == ym.name:
        raise ParameterError(f"x and y are both {x!r}; a front needs two different metrics")
    if ym.bound is None and xm.bound is not None:
        swept = xm
    elif xm.bound is None and ym.bound is not None:
        swept = ym
    else:
        raise ParameterError(
            f"the tuner minimises impedance_db, so one of x and y must be impedance_db (got {x!r} and {y!r}); "
            "the other is swept as a bound")
    if method == "weighted" and swept.kind not in ("noise_rms", "noise_asd_peak"):
        raise ParameterError(f"the weighted-sum method sweeps tune.noise_weight, so it draws noise fronts only, not {swept.name!r}")
    return _Axes(xm, ym, swept)


def _check_controller(ctrl: Controller, problem: Problem, ax: _Axes, spec: TuneSpec, fs: FrontSpec) -> Resolved:
    """The errors a point would meet, raised before anything is dispatched; the resolved lifted spec (the loud anchor's)."""
    from ..tuning.formulation import resolve

    s = ax.swept
    if s.sensor is not None and s.sensor not in ctrl.sensors:
        raise ParameterError(f"{s.name}: {ctrl.name} does not use the {s.sensor} sensor; it uses {list(ctrl.sensors)}")
    if s.kind == "delay_margin_ms" and problem.implementation is None:
        raise ParameterError("delay_margin_ms is bounded on the implementation model only: drop --ideal, or add an [implementation] table")
    if fs.x_range is not None and s.kind == "noise_rms":
        raise ParameterError("x_range does not apply to noise_rms: its front runs between its quiet and loud anchors")
    return resolve(problem, ctrl, _lift(spec, ctrl, s))  # the controller-specific rules of [tune]: free gains, bounds, bands


def _lift(spec: TuneSpec, ctrl: Controller, swept: Metric) -> TuneSpec:
    """The spec with the swept bound lifted (the loud anchor's, and the weighted sum's)."""
    if swept.kind == "noise_rms":
        return replace(spec, noise_asd_max={s: NO_BUDGET for s in ctrl.sensors}, noise_rms_max=None)
    if swept.kind == "noise_asd_peak":
        return replace(spec, noise_asd_max={**(spec.noise_asd_max or {}), swept.sensor: NO_BUDGET})
    if swept.kind == "peak_db":
        return replace(spec, resonance_peak_db=v.LIMITS["peak_db"].high, damping_ratio=None)
    if swept.kind == "tracking_error":
        return replace(spec, tracking_error_max=None)
    if swept.kind == "delay_margin_ms":
        return replace(spec, delay_margin_ms=None)
    return spec


def _bounded(spec: TuneSpec, swept: Metric, eps: float) -> tuple[TuneSpec, dict[str, Any]]:
    """The spec at bound ``eps`` of a directly bounded metric, and the fields set."""
    if swept.kind == "noise_asd_peak":
        b = {**(spec.noise_asd_max or {}), swept.sensor: eps}
        return replace(spec, noise_asd_max=b), {"noise_asd_max": b}
    if swept.kind == "noise_rms":
        return replace(spec, noise_rms_max=eps), {"noise_rms_max": eps}
    if swept.kind == "bandwidth_hz":
        return replace(spec, bandwidth_hz=eps), {"bandwidth_hz": eps}
    if swept.kind == "peak_db":
        return replace(spec, resonance_peak_db=eps, damping_ratio=None), {"resonance_peak_db": eps}
    if swept.kind == "tracking_error":
        return replace(spec, tracking_error_max=eps), {"tracking_error_max": eps}
    return replace(spec, delay_margin_ms=eps), {"delay_margin_ms": eps}


@dataclass
class _Sweep:
    """The plan of one controller's front."""

    ctrl: Controller
    spec: TuneSpec
    anchors: dict[str, TuneSpec] = field(default_factory=dict)
    # (epsilon, spec, bound) of each point, tightest first; filled once the anchors are in
    grid: list[tuple[float, TuneSpec, dict[str, Any]]] = field(default_factory=list)
    # how many parts of its starts each anchor is solved in
    parts: dict[str, int] = field(default_factory=dict)


def _grid(sw: _Sweep, ax: _Axes, fs: FrontSpec, n: int, problem: Problem, got: Mapping[str, Any]) -> None:
    """The points' bounds, tightest first, from the anchors' and references' results."""
    s, spec, ctrl = ax.swept, sw.spec, sw.ctrl
    if fs.method == "weighted":
        lifted = replace(_lift(spec, ctrl, s), method="nlp")  # the convex alpha path has no noise penalty
        for w in np.geomspace(fs.weights[1], fs.weights[0], n):  # quiet (heavy weight) first
            sw.grid.append((float(w), replace(lifted, noise_weight=float(w)), {"noise_weight": float(w)}))
        return
    if s.kind in ("noise_rms", "noise_asd_peak"):
        loud, quiet = _metrics_of(got.get("loud")), _metrics_of(got.get("quiet"))
        a = loud.get(s.name, math.nan) if loud else math.nan
        b = quiet.get(s.name, math.nan) if quiet else math.nan
        if not (math.isfinite(b) and b > 0):  # no quiet anchor: the loud one alone
            b = a
        if not (math.isfinite(b) and b > 0):
            return  # no anchor: the curve is left empty, and says why (see _assemble)
        hi = max(a, b) if math.isfinite(a) else b
        lifted = _lift(spec, ctrl, s)
        for e in np.linspace(b, hi, n) * (1 + BUDGET_RTOL):  # tightest first; each anchor just inside its end
            sp, bound = _bounded(lifted, s, float(e))
            sw.grid.append((float(e), sp, bound))
        return
    lo_hi = fs.x_range
    if lo_hi is None:
        ref = _metrics_of(got.get("ref:reference")) or {}
        loud = _metrics_of(got.get("loud")) or {}
        if s.kind == "bandwidth_hz":
            bw = problem.target.bandwidth_hz
            lo_hi = (0.5 * bw, 1.5 * bw)
        elif s.kind == "delay_margin_ms":
            x0 = loud.get(s.name, math.nan)
            lo_hi = (x0, 2 * x0)
        else:
            x1 = loud.get(s.name, math.nan)
            x0 = 0.5 * min(ref.get(s.name, x1), x1)
            lo_hi = (x0, x1)
        if not all(math.isfinite(q) and q > 0 for q in lo_hi) or not lo_hi[0] < lo_hi[1]:
            lo_hi = None
    if lo_hi is None:
        return  # no range: the curve is left empty, and says why (see _assemble)
    eps = np.linspace(lo_hi[0], lo_hi[1], n)
    if s.better == "higher" and s.kind != "bandwidth_hz":
        eps = eps[::-1]  # a higher lower bound is the tighter one
    for e in eps:
        sp, bound = _bounded(spec, s, float(e))
        sw.grid.append((float(e), sp, bound))


def _metrics_of(rec: Any) -> dict[str, float] | None:
    if not isinstance(rec, Mapping) or "metrics" not in rec or not rec["metrics"]:
        return None
    if "result" in rec and rec["result"].get("status") != Status.OPTIMAL:
        return None
    return dict(rec["metrics"])


def _cuts_of(rec: Any) -> dict[str, list[float]] | None:
    """The grid cuts a certified result record needed (its warm start's cuts), else None."""
    if _gains_of(rec) is None:
        return None
    return rec["result"].get("solver", {}).get("cuts_hz")


def _gains_of(rec: Any) -> dict[str, float] | None:
    """The gains of a certified result record (a warm start), else None."""
    if isinstance(rec, Mapping) and "result" in rec and rec["result"].get("status") == Status.OPTIMAL:
        return rec["result"].get("gains")
    return None


# ------------------------------------------------------------------ the sweep


def front(
    problem: Problem | str | Path | None = None,
    controllers: str | Iterable[str] = ("cpid",),
    x: str = "noise_rms",
    y: str = "impedance_db",
    points: int = 20,
    spec: TuneSpec | None = None,
    executor: Executor | None = None,
    *,
    front_spec: FrontSpec | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Front:
    """The trade-off front of each controller in ``x`` and ``y``, every point a certified tuning.

    Parameters
    ----------
    problem : Problem, path or None
        None: the built-in default problem; its model (the implementation
        unless the problem is ``.ideal()``) is the one tuned.
    controllers : str or iterable of str
        Registry names, e.g. ``["cpid", "pd-dob", "fsft-af"]``.
    x, y : str
        Metric names (:mod:`sea_tune.fronts.metrics`); one must be
        ``impedance_db``, the tuner's objective; the other is swept as a bound.
    points : int
        Points per controller (at least 2).
    spec : TuneSpec, optional
        The tuning spec every point starts from; default the problem's
        ``[tune]`` table. The swept bound replaces its own field.
    executor : concurrent.futures.Executor, optional
        Where the tunings run (:mod:`sea_tune.fronts.executors`); default serial, in this process.
    front_spec : FrontSpec, optional
        Method, range, chains, warm starts.
    progress : callable, optional
        ``progress(done, total)``, counting finished points (anchors and references included).

    Returns
    -------
    Front

    Raises
    ------
    SeaTuneError
        Bad input, before anything is dispatched: an unknown metric or
        controller, x equal to y, fewer than 2 points, a spec the controller
        cannot be tuned with.
    """
    return run_plan(preflight(problem, controllers, x, y, points, spec, front_spec), executor, progress)


@dataclass
class Plan:
    """A checked front request (:func:`preflight`): what :func:`run_plan` sweeps."""

    problem: Problem
    axes: _Axes
    points: int
    spec: TuneSpec
    front_spec: FrontSpec
    sweeps: list[_Sweep]


def preflight(problem: Problem | str | Path | None, controllers: str | Iterable[str], x: str, y: str, points: int,
              spec: TuneSpec | None = None, front_spec: FrontSpec | None = None) -> Plan:
    """Check a front request and plan it; raises every user error of :func:`front`, before anything runs.

    The arguments are those of :func:`front`.
    """
    fs = front_spec or FrontSpec()
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ParameterError(f"points must be a whole number >= 2, got {points!r}")
    ax = _axes(x, y, fs.method)
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    names = [controllers] if isinstance(controllers, str) else list(controllers)
    if not names:
        raise ParameterError("give at least one controller")
    if len(set(names)) != len(names):
        raise ParameterError(f"controllers are listed twice: {names}")
    base = spec if spec is not None else spec_from_problem(prob)
    sweeps = []
    lifted = []
    for name in names:
        ctrl = get_controller(name)
        lifted.append(_check_controller(ctrl, prob, ax, base, fs))
        sweeps.append(_Sweep(ctrl, base))
    for sw, r_loud in zip(sweeps, lifted):
        if fs.method == "epsilon" and ax.swept.kind != "bandwidth_hz":
            sw.anchors["loud"] = _lift(base, sw.ctrl, ax.swept)
            if ax.swept.kind in ("noise_rms", "noise_asd_peak"):
                sw.anchors["quiet"] = replace(sw.anchors["loud"], noise_weight=fs.quiet_weight, method="nlp")
            # an anchor differs from the lifted spec resolved above only in its spec's scalars (noise weight, method)
            sw.parts = {role: _anchor_parts(replace(r_loud, spec=sp)) for role, sp in sw.anchors.items()}
    return Plan(prob, ax, points, base, fs, sweeps)


def run_plan(plan: Plan, executor: Executor | None = None, progress: Callable[[int, int], None] | None = None) -> Front:
    """Sweep a :func:`preflight` plan on ``executor`` (default serial); see :func:`front`."""
    prob, ax, points, base, fs, sweeps = plan.problem, plan.axes, plan.points, plan.spec, plan.front_spec, plan.sweeps
    ex = executor or SerialExecutor()
    for sw in sweeps:
        sw.grid = []  # a plan may be run twice
    # the anchors' and references' tasks, and a first estimate of the chains' (set exactly once they are planned)
    count = _Progress(progress, sum(len(sw.anchors) * ANCHOR_PARTS + len(REFERENCES) + points + min(fs.chains, points) for sw in sweeps))

    # wave 1: anchors and reference designs
    tasks = []
    for sw in sweeps:
        c = sw.ctrl.name
        for role, sp in sw.anchors.items():
            # the anchors are the sweep's most expensive cold solves, and everything after waits for them:
            # an NLP anchor is split into ANCHOR_PARTS parts of its starts (the better certified part is the solve)
            parts = sw.parts[role]
            for part in range(parts):
                arg = {"problem": prob, "controller": c, "spec": sp, "warm": None, "start_part": (part, parts) if parts > 1 else None}
                tasks.append(Task(f"{c}/{role}#{part}", solve_task, _const(arg)))
        for which in REFERENCES:
            tasks.append(Task(f"{c}/ref:{which}", design_task, _const({"problem": prob, "controller": c, "spec": base, "which": which})))
    first = run_graph(ex, tasks, count.step)
    for sw in sweeps:
        for role in sw.anchors:
            key = f"{sw.ctrl.name}/{role}"
            first[key] = min((first.pop(f"{key}#{part}") for part in range(sw.parts[role])), key=_rank)

    # wave 2: the chains, each from its loosest bound to its tightest
    tasks = []
    for sw in sweeps:
        c = sw.ctrl.name
        _grid(sw, ax, fs, points, prob, {k.split("/", 1)[1]: r for k, r in first.items() if k.startswith(c + "/")})
        if fs.vary_seed:
            sw.grid = [(e, replace(sp, seed=sp.seed + k), b) for k, (e, sp, b) in enumerate(sw.grid)]
        loud = first.get(f"{c}/loud")
        for block in np.array_split(np.arange(len(sw.grid)), min(fs.chains, max(1, len(sw.grid)))):
            steps: list[tuple[str, ...]] = []
            for k in block[::-1]:
                key = f"{c}/p{k}"
                sp = sw.grid[k][1]
                if steps:
                    sp = replace(sp, multistart=min(fs.warm_multistart, sp.multistart))
                    tasks.append(_solve(key, prob, c, sp, tuple(steps)))
                    steps.append((key,))
                elif _gains_of(loud) is not None:
                    # a chain's head: from the loud anchor (one start: it continues the loosest bounds' branch
                    # down, where a cold solve can settle in another basin) and cold, the better kept; the
                    # loosest bound of all only from the loud anchor, whose cold solve that was (its own
                    # metric is within that bound, so the bound does not bind there)
                    warm = replace(sp, multistart=min(fs.warm_multistart, sp.multistart))
                    tasks.append(Task(key, solve_task, _const({"problem": prob, "controller": c, "spec": warm, "warm": _gains_of(loud),
                                                               "warm_cuts": _cuts_of(loud)})))
                    if k == len(sw.grid) - 1 and _loud_within(loud, ax.swept, sw.grid[k][0]):
                        steps.append((key,))
                        continue
                    tasks.append(Task(key + "/cold", solve_task, _const({"problem": prob, "controller": c, "spec": sp, "warm": None})))
                    steps.append((key, key + "/cold"))
                else:  # another chain's head: cold, with the spec's multistart
                    tasks.append(Task(key, solve_task, _const({"problem": prob, "controller": c, "spec": sp, "warm": None})))
                    steps.append((key,))
    count.total = count.done + len(tasks)  # now known: the chains' tasks
    second = run_graph(ex, tasks, count.step)

    # the best record of each point so far, and whether a repair gave it
    best: dict[str, tuple[Any, bool]] = {}
    for sw in sweeps:
        for k in range(len(sw.grid)):
            key = f"{sw.ctrl.name}/p{k}"
            best[key] = (min((second[q] for q in (key, key + "/cold") if q in second), key=_rank), False)

    # wave 3: repairs. Every certified design known to meet a point's bound is a start for it: a tighter
    # point's, and on a noise path any design (an anchor, another point) within its bound. A point that
    # one of them beats is re-solved from the best of them.
    if fs.method == "epsilon" and ax.swept.kind != "bandwidth_hz":
        for _ in range(fs.repair_rounds):
            tasks = []
            for sw in sweeps:
                c = sw.ctrl.name
                noise = ax.swept.kind in ("noise_rms", "noise_asd_peak")
                pool = [first[f"{c}/{role}"] for role in sw.anchors] if noise and sw.spec.noise_weight == 0 else []
                recs = [best[f"{c}/p{k}"][0] for k in range(len(sw.grid))]
                for k in range(len(sw.grid)):
                    f = _objective(recs[k])
                    if noise:
                        known = [r for r in pool + recs if _within(r, ax.swept, sw.grid[k][0])]
                    else:
                        known = recs[:k]
                    scored = [(_impedance(r), i) for i, r in enumerate(known) if _impedance(r) is not None]
                    if not scored:
                        continue
                    g, i = min(scored)
                    if f is None or f > g + REPAIR_DB:
                        sp = replace(sw.grid[k][1], multistart=min(fs.warm_multistart, sw.grid[k][1].multistart))
                        tasks.append(Task(f"{c}/p{k}", solve_task, _const({"problem": prob, "controller": c, "spec": sp,
                                                                             "warm": _gains_of(known[i]), "warm_cuts": _cuts_of(known[i])})))
            if not tasks:
                break
            for key, rec in run_graph(ex, tasks, count.extra).items():
                if _rank(rec) < _rank(best[key][0]):
                    best[key] = (rec, True)
    return _assemble(prob, ax, fs, sweeps, first, best)


def _impedance(rec: Any) -> float | None:
    """The impedance of a certified record: the points' objective when their spec has no noise weight."""
    m = _metrics_of(rec)
    return None if m is None else m.get("impedance_db")


def _within(rec: Any, swept: Metric, eps: float) -> bool:
    """A certified design whose swept noise metric is within ``eps`` (with the path's margin)."""
    m = _metrics_of(rec)
    return m is not None and m.get(swept.name, math.inf) <= eps / (1 + BUDGET_RTOL)


def _anchor_parts(r: Resolved) -> int:
    """ANCHOR_PARTS for an anchor (resolved) that the NLP solves; 1 for a convex one (it has no starts to split)."""
    from ..tuning.backends import choose

    try:
        return ANCHOR_PARTS if choose(r)[0].method == "nlp" else 1
    except SeaTuneError:  # the task itself reports it
        return 1


def _loud_within(loud: Any, swept: Metric, eps: float) -> bool:
    """The loud anchor meets the loosest bound of a noise sweep (always, by the grid's construction)."""
    return swept.kind in ("noise_rms", "noise_asd_peak") and _within(loud, swept, eps)


def _rank(rec: Any) -> tuple[bool, float]:
    """Order of records: certified first, then by objective."""
    f = _objective(rec)
    return (f is None, 0.0 if f is None else f)


#: an anchor's starts are split over this many tasks (a fixed number: the front does not depend on the executor)
ANCHOR_PARTS = 2

#: a point is re-solved when a design known to meet its bound is better by more than this (dB): smaller
#: differences are one design found to the solver's accuracy, and re-solving them buys nothing
REPAIR_DB = 1e-3


def _objective(rec: Any) -> float | None:
    """The tuner's objective of a certified record (what a looser bound can only lower)."""
    if isinstance(rec, Mapping) and "result" in rec and rec["result"].get("status") == Status.OPTIMAL:
        return rec["result"].get("objective")
    return None


def _const(arg: Any) -> Callable[[Mapping[str, Any]], Any]:
    return lambda _deps: arg


class _Progress:
    """Counts finished points across the waves for one ``progress(done, total)`` callback."""

    def __init__(self, fn: Callable[[int, int], None] | None, total: int) -> None:
        self.fn, self.total, self.done = fn, total, 0

    def extra(self, _done: int, _n: int) -> None:
        """A repair: not one of the points counted up front, so the bar shows it by its own count."""
        if self.fn is not None:
            self.fn(self.done, self.total)

    def step(self, _done: int, _n: int) -> None:
        self.done = min(self.done + 1, self.total)
        if self.fn is not None:
            self.fn(self.done, self.total)


def _solve(key: str, prob: Problem, controller: str, spec: TuneSpec, steps: Sequence[tuple[str, ...]]) -> Task:
    """A tuning task warm-started from a chain: the best certified result of its latest step that has one,
    with the grid cuts that result needed."""
    deps = tuple(k for step in steps for k in step)

    def payload(got: Mapping[str, Any]) -> dict[str, Any]:
        warm = cuts = None
        for step in reversed(steps):
            ok = [got[k] for k in step if _objective(got[k]) is not None]
            if ok:
                rec = min(ok, key=_objective)
                warm, cuts = _gains_of(rec), _cuts_of(rec)
                break
        return {"problem": prob, "controller": controller, "spec": spec, "warm": warm, "warm_cuts": cuts}

    return Task(key, solve_task, payload, deps)


def _point(rec: Any, controller: str, ax: _Axes, eps: float, bound: dict[str, Any], role: str = "point") -> FrontPoint:
    """A :class:`FrontPoint` from a task's record (a crash or a user error becomes a failed point)."""
    if not isinstance(rec, Mapping) or "result" not in rec:
        if isinstance(rec, Mapping) and "user_error" in rec:
            status, msg = Status.INFEASIBLE, f"this point's targets cannot be posed: {rec['user_error']}"
        else:
            status, msg = Status.SOLVER_ERROR, f"the point crashed: {rec.get('crashed', rec) if isinstance(rec, Mapping) else rec}"
        return FrontPoint(controller, None, None, status, eps, bound, {}, None, role=role, message=msg)
    res = TuneResult.from_dict(rec["result"])
    m = dict(rec.get("metrics") or {})
    xv, yv = m.get(ax.x.name), m.get(ax.y.name)
    ok = res.report is not None and xv is not None and yv is not None and math.isfinite(xv) and math.isfinite(yv)
    return FrontPoint(controller, xv if ok else None, yv if ok else None, res.status, eps, bound, m, res, role=role,
                      message=res.message)


def _assemble(prob: Problem, ax: _Axes, fs: FrontSpec, sweeps: Sequence[_Sweep], first: Mapping[str, Any],
              best: Mapping[str, tuple[Any, bool]]) -> Front:
    curves = []
    for sw in sweeps:
        c = sw.ctrl.name
        pts = []
        for k, (eps, _, bound) in enumerate(sw.grid):
            rec, repaired = best[f"{c}/p{k}"]
            pts.append(replace(_point(rec, c, ax, eps, bound), repaired=repaired))
        ok = [i for i, p in enumerate(pts) if p.certified]
        mask = _nondominated_mask([_minimised(ax.x.name, ax.y.name, pts[i].x, pts[i].y) for i in ok], _tols(ax.x.name, ax.y.name))
        for i, keep in zip(ok, mask):
            pts[i] = replace(pts[i], dominated=not keep)
        anchors = tuple(_point(first[f"{c}/{role}"], c, ax, math.nan, {}, f"anchor:{role}") for role in sw.anchors)
        refs = []
        for which, label in REFERENCES.items():
            rec = first.get(f"{c}/ref:{which}")
            if isinstance(rec, Mapping) and "metrics" in rec:
                if which == "reference" and refs and refs[0].gains == rec["gains"]:
                    continue  # the same design twice
                refs.append(ReferencePoint(c, label, rec["gains"], rec["metrics"], bool(rec["passive"]), bool(rec["stable"])))
        curves.append(Curve(c, tuple(pts), anchors, tuple(refs)))
    settings = {"front": fs.to_dict(), "tune": sweeps[0].spec.to_dict() if sweeps else {}, "swept": ax.swept.name,
                "points": max((len(sw.grid) for sw in sweeps), default=0)}
    return Front(ax.x.name, ax.y.name, tuple(curves), prob.name, prob.model, fs.method, settings)
