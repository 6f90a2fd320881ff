"""The checks of the step-response targets: a float screen for the cuts, then the proof.

Each target of :data:`~sea_tune.tuning.constraints.STEP_KINDS` holds on the
nominal loop, sampled or ideal. The screen evaluates the float step response (exact
between samples) at every knot and :data:`SCREEN_CELLS` points of every
interval up to its decay horizon; where it violates the target, its worst
local extrema (at most :data:`CUTS`) are the check's violations: times (s)
that join the constraint's time grid (:func:`~sea_tune.tuning.loop.refine_grids`).
A design the screen passes is proved: overshoot and settling by
:func:`~sea_tune.analysis.step_proof.prove_step`, the rise time by
:func:`~sea_tune.analysis.step_proof.prove_level` at that time. Each check
carries the proof's figures (:attr:`~sea_tune.tuning.check.Check.proof`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.step_proof import prove_level, prove_step
from .check import Check
from .constraints import Constraint, ConstraintKind
from .formulation import Resolved

#: points per sampling interval of the float screen
SCREEN_CELLS = 16
#: violating times per check and round
CUTS = 8
#: the screen flags a point only beyond this relative rounding
SCREEN_RTOL = 1e-9
#: the longest screen, knots (the response has decayed by 1e-10 long before, for a tuned loop)
SCREEN_KNOTS = 6000
#: the overshoot bound prove_step is given when only the settling time is asked (no overshoot bound)
NO_OVERSHOOT_BOUND = 1e6


def _screen_response(loop: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)``: the float torque step at every knot and SCREEN_CELLS points of each interval, to the decay horizon."""
    sys = loop.step_system
    n = min(sys.horizon_knots(), SCREEN_KNOTS)
    xs = sys.knots(n)
    s = sys.h * np.arange(SCREEN_CELLS) / SCREEN_CELLS
    c, d = sys.coefficients(s)
    y = xs @ c.T + d  # (knots, cells)
    t = sys.h * np.arange(n)[:, None] + s[None, :]
    return t.ravel(), y.ravel()


def _worst(t: np.ndarray, excess: np.ndarray) -> tuple[float, ...]:
    """The times of the worst local maxima of ``excess`` above 0, one per bump, at most CUTS."""
    bad = np.flatnonzero(excess > 0)
    if not bad.size:
        return ()
    left = np.concatenate([[-np.inf], excess[:-1]])
    right = np.concatenate([excess[1:], [-np.inf]])
    peaks = bad[(excess[bad] >= left[bad]) & (excess[bad] >= right[bad])]
    peaks = peaks[np.argsort(-excess[peaks])][:CUTS]
    return tuple(sorted(float(t[i]) for i in peaks if t[i] > 0))


def _screen(con: Constraint, t: np.ndarray, y: np.ndarray, yss: float) -> tuple[bool, float, tuple[float, ...]]:
    """``(met, slack, violations)`` of ``con`` on the float response."""
    tol = SCREEN_RTOL * abs(yss)
    if con.kind is ConstraintKind.STEP_OVERSHOOT:
        ex = y - con.c * yss
        return not bool(np.any(ex > tol)), 1.0 - float(np.max(y)) / (con.c * yss), _worst(t, ex - tol)
    if con.kind is ConstraintKind.STEP_SETTLING:
        after = t >= con.times_s[0] - 1e-12
        dev = np.abs(y[after] - yss) - con.c * abs(yss)
        return not bool(np.any(dev > tol)), -float(np.max(dev)) / (con.c * abs(yss)), _worst(t[after], dev - tol)
    tr = con.times_s[0]
    yr = _value_before(t, y, tr)
    return bool(yr >= con.c * yss), yr / (con.c * yss) - 1.0, () if yr >= con.c * yss else (tr,)


def _value_before(t: np.ndarray, y: np.ndarray, at: float) -> float:
    """The screen's response at the point nearest ``at`` before it (the rise check's float estimate)."""
    i = int(np.searchsorted(t, at, side="right")) - 1
    return float(y[max(i, 0)])


def step_check(con: Constraint, r: Resolved, loop: Any, prove: bool = True) -> Check:
    """``con``'s check on the nominal loop: the screen's verdict and cuts, or (``prove``) the proof's verdict and figures."""
    if not loop.stable:
        return Check(con.name, False, -math.inf, (), {"certified": False, "reason": "not certified: the loop is unstable"})
    t, y = _screen_response(loop)
    yss = loop.step_system.dc_gain
    ok, slack, viol = _screen(con, t, y, yss)
    if not ok or not prove:
        return Check(con.name, ok, slack, viol)
    if con.kind is ConstraintKind.STEP_RISE:
        return _rise_proof(con, loop, slack)
    if con.kind is ConstraintKind.STEP_OVERSHOOT:
        proof = prove_step(loop, r.spec.overshoot_pct)
        slack = 1.0 - (1.0 + proof.overshoot_upper_pct / 100.0) / con.c if math.isfinite(proof.overshoot_upper_pct) else -math.inf
    else:
        proof = prove_step(loop, NO_OVERSHOOT_BOUND, r.spec.settling_time_ms, r.spec.settling_band)
        up = proof.settling_upper
        slack = 1.0 - up / con.c if up is not None and math.isfinite(up) else -math.inf
    cut: tuple[float, ...] = ()
    if not proof.certified:  # the screen passed: cut at the screen's worst point, in case the grid lacks it
        at = t >= con.times_s[0] - 1e-12 if con.kind is ConstraintKind.STEP_SETTLING else np.ones(t.size, bool)
        cut = (float(t[at][np.argmax(np.abs(y[at] - yss) if con.kind is ConstraintKind.STEP_SETTLING else y[at])]),)
    return Check(con.name, proof.certified, slack, cut, proof.to_dict())


def _rise_proof(con: Constraint, loop: Any, slack: float) -> Check:
    tr = con.times_s[0]
    enc = prove_level(loop, tr)
    if enc is None:
        return Check(con.name, False, slack, (), {"certified": False, "reason": "not certified: the loop is unstable"})
    y_lo, y_hi, s_lo, s_hi = enc
    ok = s_lo > 0 and y_lo >= con.c * s_hi
    reason = (f"{'certified' if ok else 'not certified'}: y({1e3 * tr:g} ms) >= {y_lo:.9g} and y_ss <= {s_hi:.9g} "
              f"(proved), so y reaches {y_lo / s_hi:.6g} of its final value by then; the target is {con.c:g}")
    fig = {"certified": ok, "verdict": "certified" if ok else "not_certified", "reason": reason, "rise_time_ms": 1e3 * tr,
           "level": con.c, "value_lower": y_lo, "value_upper": y_hi, "steady_state_lower": s_lo, "steady_state_upper": s_hi}
    return Check(con.name, ok, y_lo / (con.c * s_hi) - 1.0 if s_hi > 0 else -math.inf, (), fig)
