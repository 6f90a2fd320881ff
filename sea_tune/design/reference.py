"""Reference designs: what a tuned controller must be no worse than.

The reference is the problem's ``[cpid]`` gains for the cascaded PID (or
Vallery-style starting gains when there are none) and the paper's analytic
tuning for every other controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from ..analysis.metrics import bandwidth, resonance_peak_db
from ..analysis.search import brentq
from ..errors import ParameterError, UnattainableTargetError
from ..model.controllers import Addon, Controller, get_controller
from ..model.gains import AddonGains, CPIDGains, Gains
from ..model.problem import Problem
from ..units import TWO_PI
from .rules import addon_alpha, addon_spec, analytic_gains, base_controller, closed_loop


def vallery_gains(problem: Problem) -> CPIDGains:
    """Vallery-style starting gains for the cascaded PID.

    Vallery's coefficient limits are taken at their maximum, as in the
    paper's Table 2 (``K_Ii = 0.5 K_Pi``, ``K_Io = 0.5 K_Po``); ``K_Pi`` scales
    with the target as in the paper's Table 3 designs (``K_Pi ~ j_m w_BW / 30``,
    at least ``1.5 j_m``); ``K_Po`` and ``K_Do`` then put the bandwidth on the
    target and the resonance peak on PD's analytic peak, as the paper tuned its
    cascaded PID.
    """
    from scipy.optimize import least_squares  # loaded when first needed

    plant, w_bw = problem.plant, TWO_PI * problem.target.bandwidth_hz
    kpi = max(1.5 * plant.inertia, plant.inertia * w_bw / 30.0)
    pd_peak = resonance_peak_db(closed_loop("pd", problem).H)
    cpid = get_controller("cpid")

    def gains(x: np.ndarray) -> CPIDGains:
        kpo, kdo = math.exp(x[0]), math.exp(x[1])
        return CPIDGains(KPo=kpo, KIo=0.5 * kpo, KDo=kdo, KPi=kpi, KIi=0.5 * kpi)

    def resid(x: np.ndarray) -> list[float]:
        try:
            cl = closed_loop(cpid, problem, gains(x))
        except (OverflowError, ParameterError):  # a search step beyond the float range: a poor point, not an error
            return [10.0, 10.0]
        if not np.all(cl.H.poles().real < 0):
            return [10.0, 10.0]
        bw = bandwidth(cl.H)
        return [math.log(bw / w_bw) if math.isfinite(bw) else 10.0, (resonance_peak_db(cl.H) - pd_peak) / 3.0]

    # start: the outer loop alone would give a bandwidth ~ k KPo / (1 + k KDo)
    x0 = np.array([math.log(w_bw / plant.stiffness * 3.0), math.log(1.0 / plant.stiffness * 10.0)])
    sol = least_squares(resid, x0, method="lm", xtol=1e-12, ftol=1e-12, max_nfev=400)
    if np.max(np.abs(sol.fun)) > 1e-3:
        raise UnattainableTargetError(
            f"no Vallery-style cascaded PID reaches target.bandwidth_hz = {problem.target.bandwidth_hz:g} "
            f"with PD's resonance peak ({pd_peak:.3g} dB); give reference gains in [cpid]"
        )
    return gains(sol.x)


def loop_bandwidth_hz(controller: Controller, problem: Problem, gains: Gains) -> float:
    """-3 dB bandwidth (Hz) of the loop on the problem's model (ideal or sampled); nan if unstable."""
    return closed_loop(controller, problem, gains).bandwidth_hz()


def _retarget(make: Callable[[float], Gains], controller: Controller, problem: Problem, target_hz: float,
              lo: float, hi: float) -> tuple[Gains, float] | None:
    """The setting x in [lo, hi] (log-scanned, then Brent) at which ``make(x)`` has the target bandwidth on the model."""
    def f(x: float) -> float:
        try:
            bw = loop_bandwidth_hz(controller, problem, make(x))
        except (UnattainableTargetError, ParameterError):
            return -math.inf  # the rule cannot make that setting: treat it as too slow
        return math.log(bw / target_hz) if math.isfinite(bw) and bw > 0 else math.nan

    xs = np.geomspace(lo, hi, 17)
    vals = [f(x) for x in xs]
    for x0, x1, v0, v1 in zip(xs, xs[1:], vals, vals[1:]):
        if math.isfinite(v0) and math.isfinite(v1) and v0 < 0 <= v1:
            x = brentq(f, x0, x1, xtol=1e-10 * x1, rtol=1e-10)
            return make(x), x
    return None


#: a reference whose |H| sags this far below 0 dB under half its bandwidth is no design at that target: its
#: first -3 dB crossing lies far below it (dB; the leaky integrators lower |H| at low frequency)
SAG_DB = 3.0


def _inner_scaled(g: CPIDGains, x: float) -> CPIDGains:
    """The cascaded PID with its inner PI (K_Pi, K_Ii) scaled by ``x``, as the paper's Table 3 retargets it."""
    return replace(g, KPi=g.KPi * x, KIi=g.KIi * x)


def _sag_db(controller: Controller, problem: Problem, gains: Gains, target_hz: float) -> float:
    """How far ``|H|`` falls below 0 dB between 1e-3 F and F / 2 (dB, >= 0)."""
    H = closed_loop(controller, problem, gains).H
    w = TWO_PI * np.geomspace(1e-3 * target_hz, 0.5 * target_hz, 400)
    return float(max(0.0, -20 * np.log10(np.min(H.mag(w)))))


#: reference designs already computed, by the repr of their arguments (every argument is a frozen value)
_MEMO: dict[str, tuple[Gains, str]] = {}
_MEMO_SIZE = 64


def reference_design(controller: Controller, problem: Problem, bandwidth_hz: float | None = None,
                     scenarios: Sequence[Problem] = ()) -> tuple[Gains, str]:
    """The design a tuned controller must be no worse than, and where it comes from.

    Remembered for the last few arguments: a sweep tunes many points against
    one reference, and on the implementation model an add-on's reference
    alpha costs a proof per scenario.

    At the problem's own target on the ideal model this is the paper's
    analytic tuning (the problem's ``[cpid]`` gains for the cascaded PID, or
    Vallery-style gains without them). For another target ``F``, or on the
    implementation model, it is the same design *retargeted* so that the
    loop on the problem's model has bandwidth ``F``: the analytic rule with its
    bandwidth setting moved (as the paper retuned FSFt, FSFm and MRAC on its
    hardware), or the cascaded PID's inner PI scaled (as the paper's Table 3
    scales K_Pi, K_Ii with the target). Where no setting reaches ``F`` the
    design at the problem's target is kept, and the words say so. An add-on
    gets the retargeted inner design and the marginally passive alpha on the
    problem's model.

    Parameters
    ----------
    controller : Controller
    problem : Problem
    bandwidth_hz : float, optional
        The tuning target ``F``; default the problem's own.
    scenarios : sequence of Problem
        Variations (more delay, plant errors) that an add-on's alpha must also
        be passive in: on the implementation model the reference alpha is the
        largest one passive in every scenario.
    """
    key = repr((controller.name, problem, bandwidth_hz, tuple(scenarios)))
    if key not in _MEMO:
        if len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = _reference_design(controller, problem, bandwidth_hz, scenarios)
    return _MEMO[key]


def _reference_design(controller: Controller, problem: Problem, bandwidth_hz: float | None,
                      scenarios: Sequence[Problem]) -> tuple[Gains, str]:
    target = problem.target.bandwidth_hz if bandwidth_hz is None else float(bandwidth_hz)
    if isinstance(controller, Addon):
        inner, src = reference_design(controller.inner, problem, bandwidth_hz, scenarios)
        spec = addon_spec(controller, problem)
        try:
            alpha = addon_alpha(controller, problem, inner, spec, scenarios)
            return AddonGains(inner=inner, alpha=alpha, filter_hz=spec.filter_hz), src
        except UnattainableTargetError:
            # the inner loop is not passive, so no passive alpha exists: start from alpha = 0
            alpha = 0.0 if spec.alpha is None else spec.alpha
            return (
                AddonGains(inner=inner, alpha=alpha, filter_hz=spec.filter_hz),
                f"{src}, with alpha = {alpha:g} (the inner {controller.inner.name} is not passive, so no passive alpha exists)",
            )
    base = base_controller(controller)
    if base.name == "cpid":
        if problem.cpid is None:
            problem = replace(problem, cpid=vallery_gains(problem.ideal().with_bandwidth(target)))
            src = f"Vallery-style starting gains at {target:g} Hz (the problem has no [cpid] gains)"
        else:
            src = "the problem's [cpid] reference gains"
    else:
        src = _PLAIN
    plain = analytic_gains(controller, problem)
    if problem.implementation is None and target == problem.target.bandwidth_hz:
        return plain, src
    model = "ideal" if problem.implementation is None else "implemented"
    if base.name == "cpid":
        g0 = problem.cpid

        found = _retarget(lambda x: _inner_scaled(g0, x), controller, problem, target, 0.05, 20.0)
        sag = None if found is None else _sag_db(controller, problem, found[0], target)
        if found is not None and sag <= SAG_DB:
            return found[0], f"{src} with the inner PI (K_Pi, K_Ii) scaled by {found[1]:.4g}, so that the {model} loop's bandwidth is {target:g} Hz"
        # far below the problem's target, the scaled gains sag to -3 dB well below F: design afresh at F
        vallery_why = "no Vallery-style design reaches it either"
        try:
            gv = None if src.startswith("Vallery") else vallery_gains(problem.ideal().with_bandwidth(target))
        except UnattainableTargetError:
            gv = None
        if gv is not None:
            vallery_why = f"and so does a Vallery-style design at {target:g} Hz"
            fv = _retarget(lambda x: _inner_scaled(gv, x), controller, problem, target, 0.05, 20.0)
            if fv is not None and _sag_db(controller, problem, fv[0], target) <= SAG_DB:
                why = "" if sag is None else f" (the [cpid] gains scaled to {target:g} Hz sag {sag:.2g} dB below 0 dB under it)"
                return fv[0], (f"Vallery-style gains at {target:g} Hz with the inner PI scaled by {fv[1]:.4g}, so that the {model} "
                               f"loop's bandwidth is {target:g} Hz{why}")
        if found is not None:
            return found[0], (f"{src} with the inner PI (K_Pi, K_Ii) scaled by {found[1]:.4g}, so that the {model} loop's bandwidth "
                              f"is {target:g} Hz; but its |H| falls {sag:.2g} dB below 0 dB under {target / 2:g} Hz, so it misses the bandwidth "
                              f"target itself, {vallery_why})")
    else:
        found = _retarget(lambda x: analytic_gains(controller, problem.with_bandwidth(x)), controller, problem, target,
                          target / 10.0, target * 3.0)
        if found is not None:
            return found[0], f"the paper's analytic tuning at {found[1]:.4g} Hz, so that the {model} loop's bandwidth is {target:g} Hz"
    return plain, f"{src} (no setting of it reaches {target:g} Hz on the {model} loop; kept at the problem's target)"


_PLAIN = "the paper's analytic tuning"
