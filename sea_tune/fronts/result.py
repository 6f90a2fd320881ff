"""What a front returns: :class:`Front`, one :class:`Curve` per controller, its :class:`FrontPoint` s, and dominance.

Every type here is frozen and round-trips through ``to_dict`` / ``from_dict``
(the JSON of ``sea-tune pareto``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._io import json_safe, write_atomic
from ..status import Status
from ..tuning.result import TuneResult
from .metrics import get_metric

#: wall-clock fields of results: the only ones that differ between two runs of the same front
WALL_TIME_KEYS = frozenset({"solve_time_s", "build_s", "solve_s", "wall_s"})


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

    @property
    def why_empty(self) -> str:
        """Why the sweep has no points, in words (empty when it has some).

        The range of the swept bound comes from the anchors (and, for a
        directly bounded metric, the reference design): a sweep is empty when
        they leave none, most often because the anchors themselves failed.
        """
        if self.points:
            return ""
        failed = [f"the {a.role.split(':')[-1]} anchor is {a.status}: {a.message}" for a in self.anchors if not a.certified]
        if failed:
            return "no points: " + "; ".join(failed)
        return ("no points: the anchors and the reference design leave no range of the swept bound "
                "(give FrontSpec.x_range, or check the controller's reference with `sea-tune solve`)")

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
        keep = nondominated_mask([minimised(self.x, self.y, p.x, p.y) for p in pts], metric_tolerances(self.x, self.y))
        return sorted((p for p, k in zip(pts, keep) if k), key=lambda p: (p.x, p.y))

    def hypervolume(self, ref: tuple[float, float], controller: str | None = None) -> float:
        """Area dominated by the non-dominated points and bounded by ``ref`` (exact, 2-D), in x-unit times y-unit.

        A higher-is-better metric counts from ``ref`` upwards. Points not
        strictly better than ``ref`` in both metrics add nothing.
        """
        rx, ry = minimised(self.x, self.y, *ref)
        pts = sorted(q for q in (minimised(self.x, self.y, p.x, p.y) for p in self.nondominated(controller)) if q[0] < rx and q[1] < ry)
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


def minimised(x: str, y: str, xv: float, yv: float) -> tuple[float, float]:
    """The point ``(xv, yv)`` in metrics ``x`` and ``y`` with each sign set so that lower is better."""
    return get_metric(x).sign * xv, get_metric(y).sign * yv


#: two values of the tuner's objective closer than this are one design, (relative, absolute dB): its optimum
#: is found to about 1e-7 dB, so differences below are where the solver stopped, not the design
SAME_OBJECTIVE = (1e-6, 1e-6)
#: the same for the other metrics, which are measured to about 1e-9 relative (quadrature, root polishing)
SAME_METRIC = (1e-9, 0.0)
Tol = tuple[float, float]


def metric_tolerances(x: str, y: str) -> tuple[Tol, Tol]:
    """The :func:`dominates` tolerances of metrics ``x`` and ``y``: the objective's or another metric's."""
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


def nondominated_mask(pts: Sequence[tuple[float, float]], tols: tuple[Tol, Tol] = (SAME_METRIC, SAME_OBJECTIVE)) -> list[bool]:
    """True where no other point dominates (minimisation, :func:`dominates`)."""
    return [not any(j != i and dominates(q, p, tols) for j, q in enumerate(pts)) for i, p in enumerate(pts)]
