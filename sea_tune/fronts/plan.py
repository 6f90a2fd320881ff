"""The plan of a front: the request checked (:func:`preflight`), the anchors' specs, and the sweep's grid of bounds.

**Epsilon-constraint over the tuner.** The tuner minimises the apparent
impedance (``impedance_db``) subject to certified bounds; a front sweeps one
of those bounds, the epsilon, and re-tunes at each value.

* A metric the tuner bounds directly (``noise_asd_peak:SENSOR``,
  ``bandwidth_hz``, ``peak_db``, ``tracking_error``, ``delay_margin_ms``,
  and on the implementation model ``overshoot_pct`` and ``settling_time_ms``)
  is swept as that bound, over ``FrontSpec.x_range`` or a default range
  (see :class:`~sea_tune.fronts.spec.FrontSpec`).
* ``noise_rms`` is swept as ``tune.noise_rms_max``, the tuner's bound on
  the total RMS noise torque (every sensor's noise-ASD budget lifted),
  between two anchors solved first: the *loud* anchor, the lowest
  impedance with no noise bound, and the *quiet* anchor, the lowest noise
  penalty (``noise_weight`` large). The quiet anchor meets every bound of
  the sweep and the loud one the loosest. The quiet anchor minimises the
  penalty (the noise PSD averaged over log-frequency), not the RMS itself,
  so designs a little quieter in RMS than the front's quiet end can exist.

**Weighted sum** (``FrontSpec.method = "weighted"``): sweeps
``tune.noise_weight`` with the noise budgets lifted. It reaches only the
convex hull of the front, spaces its points by the weight rather than along
the front, and its penalty is the noise PSD averaged over log-frequency, not
the RMS.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .. import _validate as v
from ..errors import ParameterError, SeaTuneError
from ..model.controllers import Controller, get_controller
from ..model.problem import Problem, load_problem
from ..tuning.spec import TuneSpec, spec_from_problem
from .metrics import Metric, get_metric
from .spec import FrontSpec

if TYPE_CHECKING:
    from ..tuning.formulation import Resolved
    from .tasks import DesignOutcome, PointOutcome

#: the designs drawn beside each front
REFERENCES = {"analytic": "the paper's analytic tuning", "reference": "the tuner's reference design"}
#: a noise budget "lifted": the largest the spec accepts (tune.noise_asd_max, N m)
NO_BUDGET = v.LIMITS["torque_asd"].high
#: relative room above an anchor's measured ASD peak in the path's budgets (the tuner proves them exactly)
BUDGET_RTOL = 1e-5
#: an anchor's starts are split over this many tasks (a fixed number: the front does not depend on the executor)
ANCHOR_PARTS = 2
#: the swept metrics that are noise: their fronts run between a loud and a quiet anchor
NOISE_KINDS = ("noise_rms", "noise_asd_peak")
#: the step-response metrics the tuner bounds (implementation model), and the low end of their default range
#: as a fraction of the unbounded (loud) design's figure: on the default cascaded PID that is 11 % to 19 %
#: overshoot, inside what the default budgets allow (about 8 % at best, with the motor-velocity noise budget)
STEP_METRICS = ("overshoot_pct", "settling_time_ms")
STEP_RANGE = 0.6


@dataclass(frozen=True)
class Axes:
    """A front's two metrics, and which of them is swept as a bound (the other is the tuner's objective)."""

    x: Metric
    y: Metric
    swept: Metric


class GridPoint(NamedTuple):
    """One point of a sweep: its epsilon, the spec it is tuned with, and the spec fields the bound set."""

    epsilon: float
    spec: TuneSpec
    bound: dict[str, Any]


@dataclass(frozen=True)
class Sweep:
    """The plan of one controller's front.

    Attributes
    ----------
    ctrl : Controller
    spec : TuneSpec
        The spec every point starts from.
    anchors : dict
        ``{role: spec}`` of the anchors solved first (``"loud"``, and ``"quiet"`` on a noise front).
    parts : dict
        ``{role: n}``: how many parts of its starts each anchor is solved in.
    """

    ctrl: Controller
    spec: TuneSpec
    anchors: dict[str, TuneSpec] = field(default_factory=dict)
    parts: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """A checked front request (:func:`preflight`): what :func:`~sea_tune.fronts.run.run_plan` sweeps."""

    problem: Problem
    axes: Axes
    points: int
    spec: TuneSpec
    front_spec: FrontSpec
    sweeps: tuple[Sweep, ...]


def preflight(problem: Problem | str | Path | None, controllers: str | Iterable[str], x: str, y: str, points: int,
              spec: TuneSpec | None = None, front_spec: FrontSpec | None = None) -> Plan:
    """Check a front request and plan it; raises every user error of :func:`~sea_tune.fronts.run.front`, before anything runs.

    The arguments are those of :func:`~sea_tune.fronts.run.front`.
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
    # every controller is checked before any anchor is planned
    checked = [(ctrl, _check_controller(ctrl, prob, ax, base, fs)) for ctrl in (get_controller(n) for n in names)]
    return Plan(prob, ax, points, base, fs, tuple(_sweep(ctrl, r_loud, base, ax, fs) for ctrl, r_loud in checked))


def _sweep(ctrl: Controller, r_loud: Resolved, base: TuneSpec, ax: Axes, fs: FrontSpec) -> Sweep:
    """One controller's plan: its anchors' specs and how many parts each is solved in."""
    anchors: dict[str, TuneSpec] = {}
    if fs.method == "epsilon" and ax.swept.kind != "bandwidth_hz":
        anchors["loud"] = lift(base, ctrl, ax.swept)
        if ax.swept.kind in NOISE_KINDS:
            anchors["quiet"] = replace(anchors["loud"], noise_weight=fs.quiet_weight, method="nlp")
    # an anchor differs from the lifted spec resolved above only in its spec's scalars (noise weight, method)
    parts = {role: _anchor_parts(replace(r_loud, spec=sp)) for role, sp in anchors.items()}
    return Sweep(ctrl, base, anchors, parts)


def _axes(x: str, y: str, method: str) -> Axes:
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
    if method == "weighted" and swept.kind not in NOISE_KINDS:
        raise ParameterError(f"the weighted-sum method sweeps tune.noise_weight, so it draws noise fronts only, not {swept.name!r}")
    return Axes(xm, ym, swept)


def _check_controller(ctrl: Controller, problem: Problem, ax: Axes, spec: TuneSpec, fs: FrontSpec) -> Resolved:
    """The errors a point would meet, raised before anything is dispatched; the resolved lifted spec (the loud anchor's)."""
    from ..tuning.formulation import resolve

    s = ax.swept
    if s.sensor is not None and s.sensor not in ctrl.sensors:
        raise ParameterError(f"{s.name}: {ctrl.name} does not use the {s.sensor} sensor; it uses {list(ctrl.sensors)}")
    if s.kind in ("delay_margin_ms", *STEP_METRICS) and problem.implementation is None:
        raise ParameterError(f"{s.kind} is bounded on the implementation model only: drop --ideal, or add an [implementation] table")
    if fs.x_range is not None and s.kind == "noise_rms":
        raise ParameterError("x_range does not apply to noise_rms: its front runs between its quiet and loud anchors")
    return resolve(problem, ctrl, lift(spec, ctrl, s))  # the controller-specific rules of [tune]: free gains, bounds, bands


def _anchor_parts(r: Resolved) -> int:
    """ANCHOR_PARTS for an anchor (resolved) that the NLP solves; 1 for a convex one (it has no starts to split)."""
    from ..tuning.backends import choose

    try:
        return ANCHOR_PARTS if choose(r)[0].method == "nlp" else 1
    except SeaTuneError:  # the task itself reports it
        return 1


def lift(spec: TuneSpec, ctrl: Controller, swept: Metric) -> TuneSpec:
    """The spec with the swept bound lifted (the loud anchor's, and the weighted sum's)."""
    if swept.kind == "noise_rms":
        return replace(spec, noise_asd_max={s: NO_BUDGET for s in ctrl.sensors}, noise_rms_max=None)
    if swept.kind == "noise_asd_peak":
        return replace(spec, noise_asd_max={**(spec.noise_asd_max or {}), swept.sensor: NO_BUDGET})
    if swept.kind == "peak_db":
        return replace(spec, resonance_peak_db=v.LIMITS["peak_db"].high, damping_ratio=None)
    if swept.kind == "tracking_error":
        return replace(spec, tracking_error_max=None)
    if swept.kind in ("delay_margin_ms", *STEP_METRICS):
        return replace(spec, **{swept.kind: None})
    return spec


def _bounded(spec: TuneSpec, swept: Metric, eps: float) -> GridPoint:
    """The point at bound ``eps`` of a directly bounded metric: its spec, and the fields set."""
    if swept.kind == "noise_asd_peak":
        b = {**(spec.noise_asd_max or {}), swept.sensor: eps}
        return GridPoint(eps, replace(spec, noise_asd_max=b), {"noise_asd_max": b})
    if swept.kind == "noise_rms":
        return GridPoint(eps, replace(spec, noise_rms_max=eps), {"noise_rms_max": eps})
    if swept.kind == "bandwidth_hz":
        return GridPoint(eps, replace(spec, bandwidth_hz=eps), {"bandwidth_hz": eps})
    if swept.kind == "peak_db":
        return GridPoint(eps, replace(spec, resonance_peak_db=eps, damping_ratio=None), {"resonance_peak_db": eps})
    if swept.kind == "tracking_error":
        return GridPoint(eps, replace(spec, tracking_error_max=eps), {"tracking_error_max": eps})
    if swept.kind in STEP_METRICS:
        return GridPoint(eps, replace(spec, **{swept.kind: eps}), {swept.kind: eps})
    return GridPoint(eps, replace(spec, delay_margin_ms=eps), {"delay_margin_ms": eps})


# ---------------------------------------------------------------- the grid


def point_grid(plan: Plan, sw: Sweep, anchors: Mapping[str, PointOutcome],
               reference: DesignOutcome | None) -> list[GridPoint]:
    """The points of one controller's sweep, tightest bound first, from its anchors and reference design.

    Empty when the anchors or the reference leave no range (the curve then
    has no points, and says why). With ``FrontSpec.vary_seed`` point ``k``
    draws its starts with ``seed + k``.
    """
    fs, s, n = plan.front_spec, plan.axes.swept, plan.points
    if fs.method == "weighted":
        lifted = replace(lift(sw.spec, sw.ctrl, s), method="nlp")  # the convex alpha path has no noise penalty
        ws = (float(w) for w in np.geomspace(fs.weights[1], fs.weights[0], n))  # quiet (heavy weight) first
        grid = [GridPoint(w, replace(lifted, noise_weight=w), {"noise_weight": w}) for w in ws]
    elif s.kind in NOISE_KINDS:
        grid = _noise_grid(sw, s, n, anchors)
    else:
        lo_hi = fs.x_range if fs.x_range is not None else _default_range(plan, s, anchors, reference)
        grid = [] if lo_hi is None else _range_grid(sw.spec, s, n, lo_hi)
    if fs.vary_seed:
        grid = [GridPoint(e, replace(sp, seed=sp.seed + k), b) for k, (e, sp, b) in enumerate(grid)]
    return grid


def _noise_grid(sw: Sweep, s: Metric, n: int, anchors: Mapping[str, PointOutcome]) -> list[GridPoint]:
    """A noise sweep's bounds: from the quiet anchor's value to the loud one's (the loud one alone if no quiet)."""
    loud, quiet = (None if anchors.get(r) is None else anchors[r].metrics_or_none for r in ("loud", "quiet"))
    a = loud.get(s.name, math.nan) if loud else math.nan
    b = quiet.get(s.name, math.nan) if quiet else math.nan
    if not (math.isfinite(b) and b > 0):  # no quiet anchor: the loud one alone
        b = a
    if not (math.isfinite(b) and b > 0):
        return []  # no anchor
    hi = max(a, b) if math.isfinite(a) else b
    lifted = lift(sw.spec, sw.ctrl, s)
    # tightest first; each anchor just inside its end
    return [_bounded(lifted, s, float(e)) for e in np.linspace(b, hi, n) * (1 + BUDGET_RTOL)]


def _default_range(plan: Plan, s: Metric, anchors: Mapping[str, PointOutcome],
                   reference: DesignOutcome | None) -> tuple[float, float] | None:
    """The range of a directly bounded metric without ``x_range`` (see :class:`FrontSpec`), or None."""
    ref = (None if reference is None else reference.metrics_or_none) or {}
    loud = (None if anchors.get("loud") is None else anchors["loud"].metrics_or_none) or {}
    if s.kind == "bandwidth_hz":
        bw = plan.problem.target.bandwidth_hz
        lo_hi = (0.5 * bw, 1.5 * bw)
    elif s.kind == "delay_margin_ms":
        x0 = loud.get(s.name, math.nan)
        lo_hi = (x0, 2 * x0)
    elif s.kind in STEP_METRICS:  # below the unbounded design's figure: every cut of it costs impedance
        x1 = loud.get(s.name, math.nan)
        lo_hi = (STEP_RANGE * x1, x1)
    else:
        x1 = loud.get(s.name, math.nan)
        x0 = 0.5 * min(ref.get(s.name, x1), x1)
        lo_hi = (x0, x1)
    if not all(math.isfinite(q) and q > 0 for q in lo_hi) or not lo_hi[0] < lo_hi[1]:
        return None
    return lo_hi


def _range_grid(spec: TuneSpec, s: Metric, n: int, lo_hi: tuple[float, float]) -> list[GridPoint]:
    eps = np.linspace(lo_hi[0], lo_hi[1], n)
    if s.better == "higher" and s.kind != "bandwidth_hz":
        eps = eps[::-1]  # a higher lower bound is the tighter one
    return [_bounded(spec, s, float(e)) for e in eps]
