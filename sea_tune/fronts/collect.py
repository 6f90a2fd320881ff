"""Collect a front: the outcomes of a plan's tasks assembled into a :class:`~sea_tune.fronts.result.Front`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from ..status import Status
from .plan import REFERENCES, Axes, GridPoint, Plan
from .result import Curve, Front, FrontPoint, ReferencePoint, metric_tolerances, minimised, nondominated_mask
from .tasks import DesignOutcome, PointOutcome, TaskKey


def assemble(plan: Plan, grids: Mapping[str, Sequence[GridPoint]], anchors: Mapping[str, Mapping[str, PointOutcome]],
             refs: Mapping[str, Mapping[str, DesignOutcome]], best: Mapping[TaskKey, tuple[PointOutcome, bool]]) -> Front:
    """The front of a run: each controller's points (marked dominated or not), anchors and reference designs.

    Parameters
    ----------
    plan : Plan
    grids : dict
        ``{controller: [GridPoint]}``, the points swept.
    anchors, refs : dict
        ``{controller: {role: outcome}}`` of the anchors and the reference designs.
    best : dict
        ``{TaskKey.point(controller, k): (outcome, repaired)}``.
    """
    ax, fs = plan.axes, plan.front_spec
    curves = []
    for sw in plan.sweeps:
        c = sw.ctrl.name
        pts = _points(c, ax, grids[c], best)
        ends = tuple(_point(out, c, ax, math.nan, {}, f"anchor:{role}") for role, out in anchors[c].items())
        curves.append(Curve(c, pts, ends, _references(c, refs[c])))
    settings = {"front": fs.to_dict(), "tune": plan.sweeps[0].spec.to_dict() if plan.sweeps else {}, "swept": ax.swept.name,
                "points": max((len(grids[sw.ctrl.name]) for sw in plan.sweeps), default=0)}
    return Front(ax.x.name, ax.y.name, tuple(curves), plan.problem.name, plan.problem.model, fs.method, settings)


def _points(c: str, ax: Axes, grid: Sequence[GridPoint], best: Mapping[TaskKey, tuple[PointOutcome, bool]]) -> tuple[FrontPoint, ...]:
    """One controller's sweep points, in sweep order, each certified one marked dominated or not."""
    pts = []
    for k, (eps, _, bound) in enumerate(grid):
        out, repaired = best[TaskKey.point(c, k)]
        pts.append(replace(_point(out, c, ax, eps, bound), repaired=repaired))
    ok = [i for i, p in enumerate(pts) if p.certified]
    mask = nondominated_mask([minimised(ax.x.name, ax.y.name, pts[i].x, pts[i].y) for i in ok],
                             metric_tolerances(ax.x.name, ax.y.name))
    for i, keep in zip(ok, mask):
        pts[i] = replace(pts[i], dominated=not keep)
    return tuple(pts)


def _point(out: PointOutcome, controller: str, ax: Axes, eps: float, bound: dict[str, Any], role: str = "point") -> FrontPoint:
    """A :class:`FrontPoint` from a task's outcome (a crash or a user error becomes a failed point)."""
    res = out.tune_result()
    if res is None:
        if out.user_error is not None:
            status, msg = Status.INFEASIBLE, f"this point's targets cannot be posed: {out.user_error}"
        else:
            status, msg = Status.SOLVER_ERROR, f"the point crashed: {out.crashed}"
        return FrontPoint(controller, None, None, status, eps, bound, {}, None, role=role, message=msg)
    m = dict(out.metrics)
    xv, yv = m.get(ax.x.name), m.get(ax.y.name)
    ok = res.report is not None and xv is not None and yv is not None and math.isfinite(xv) and math.isfinite(yv)
    return FrontPoint(controller, xv if ok else None, yv if ok else None, res.status, eps, bound, m, res, role=role,
                      message=res.message)


def _references(c: str, refs: Mapping[str, DesignOutcome]) -> tuple[ReferencePoint, ...]:
    """The reference designs drawn beside a curve (the tuner's reference left out when it is the analytic one)."""
    out: list[ReferencePoint] = []
    for which, label in REFERENCES.items():
        d = refs.get(which)
        if d is None or not d.ok:
            continue
        if which == "reference" and out and out[0].gains == d.gains:
            continue  # the same design twice
        out.append(ReferencePoint(c, label, d.gains, dict(d.metrics), bool(d.passive), bool(d.stable)))
    return tuple(out)
