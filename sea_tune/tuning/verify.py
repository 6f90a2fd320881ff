"""Verification of a tuned answer: every constraint decided on its band, and stability.

On the ideal model each constraint is a polynomial inequality in ``x = w^2``
decided exactly (Sturm), here. On the implementation model each is an
inequality between products of entire functions of ``theta = w T``, proved
with ball arithmetic on its band (:mod:`sea_tune.tuning.verify_sampled`).
:func:`verification` picks the model's :class:`~sea_tune.tuning.check.Verification`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..analysis.loops import build_closed_loop
from ..analysis.summary import summarize
from ..exact.poly import Poly, peval, psub
from ..exact.rational import Q, to_exact
from ..exact.roots import ratio_extrema
from ..exact.sign import is_hurwitz, nonnegative_on_interval
from ..model.gains import Gains
from ..units import TWO_PI
from .check import Check, Verification, verify_integral
from .constraints import Constraint, x_polys
from .formulation import Resolved, by_model
from .verify_sampled import SampledVerification
from .verify_step import step_check


def verify(con: Constraint, xp_exact: Mapping[str, Poly]) -> Check:
    """Decide one constraint exactly on its band, and measure its slack."""
    a, b = (to_exact(p) for p in con.polys(xp_exact))
    qc = Q(con.c)
    p = psub(a, [qc * x for x in b]) if con.sense == ">=" else psub([qc * x for x in b], a)
    x_lo, x_hi = (TWO_PI * con.lo_hz) ** 2, (TWO_PI * con.hi_hz) ** 2
    if con.point:
        ok = peval(to_exact(p), Q(x_lo)) >= 0
    else:
        ok = nonnegative_on_interval(p, x_lo, None if math.isinf(x_hi) else x_hi)[0]
    slack, worst = _slack(con, a, b, xp_exact, x_lo, x_hi)
    viol = () if ok else tuple(math.sqrt(x) / TWO_PI for x in worst if x > 0 and math.isfinite(x))
    return Check(con.name, bool(ok), slack, viol)


def _slack(con: Constraint, a: Poly, b: Poly, xp: Mapping[str, Poly], x_lo: float, x_hi: float) -> tuple[float, list[float]]:
    """Normalised slack on the band and the points where the ratio is worst (floats)."""
    if con.point:
        r = float(peval(a, Q(x_lo))) / float(peval(b, Q(x_lo)))
        return (r / con.c - 1.0) if con.sense == ">=" else (1.0 - r / con.c), [x_lo]
    if con.passivity_like:
        # Re Z / |Z| = cos(phase Z), taken at the stationary points of Re Z (where a touching
        # minimum of Re Z sits); an estimate for reporting slack and binding, not for the verdict
        cands = ratio_extrema(a, b)
        vals = []
        for val, x in cands:
            if not (x_lo <= x <= x_hi):
                continue
            zn = _ratio_at(xp["zn2"], xp["zd2"], x)
            re = val - con.c
            vals.append((re / math.sqrt(zn) if zn > 0 else math.copysign(math.inf, re), x))
        if not vals:
            return math.inf, []
        m = min(v for v, _ in vals)
        return m, [x for v, x in vals if v < 0]
    cands = [(val, x) for val, x in ratio_extrema(a, b) if x_lo <= x <= x_hi]
    for x in (x_lo, x_hi):
        if math.isfinite(x) and x > 0:
            cands.append((_ratio_at(a, b, x), x))
    if not cands:
        return math.inf, []
    if con.sense == ">=":
        m = min(v for v, _ in cands)
        return m / con.c - 1.0, [x for v, x in cands if v < con.c]
    m = max(v for v, _ in cands)
    return 1.0 - m / con.c, [x for v, x in cands if v > con.c]


def _ratio_at(a: Poly, b: Poly, x: float) -> float:
    if math.isinf(x):
        return float("nan")
    qx = Q(x)
    den = peval(to_exact(b), qx)
    return float(peval(to_exact(a), qx) / den) if den != 0 else math.inf


class ExactVerification(Verification):
    """The ideal model: every constraint decided exactly (Sturm), stability by Routh-Hurwitz, passivity certified."""

    def check_all(self, r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
        cl = r.controller.closed_loop(r.problem.plant, gains, exact=True)
        stable = is_hurwitz(cl.h_den)
        xp = x_polys(cl, r.controller.sensors)
        loop = build_closed_loop(r.controller, r.problem, gains) if any(c.timed for c in r.constraints) else None
        checks = [step_check(c, r, loop) if c.timed else verify_integral(c, r, gains) if c.integral else verify(c, xp)
                  for c in r.constraints if not c.equality]  # a step target: screened, then proved (prove_step)
        return checks, stable

    def certify(self, r: Resolved, gains: Gains) -> tuple[Any, Any]:
        loop = build_closed_loop(r.controller, r.problem, gains)
        return loop.passivity(), summarize(loop, r.problem, prove_bandwidth=True)  # the exact certificate, which the summary reuses

    def scenarios(self, r: Resolved, gains: Gains, checks: list[Check] | None = None) -> list[dict[str, Any]]:
        loop = build_closed_loop(r.controller, r.problem, gains)
        poles = loop.poles()
        slowest = float(np.max(poles.real)) if poles.size else -math.inf
        pas = loop.passivity()
        return [{"name": "nominal", "stable": loop.stable, "spectral_radius": None, "max_pole_real_rad_s": slowest,
                 "passive": pas.passive, "min_re_z": pas.min_re_z, "min_re_z_hz": pas.min_re_z_hz}]

    def words(self, r: Resolved, cert: Any) -> tuple[str, str]:
        return "every constraint verified exactly", ("passive (exact certificate)" if cert.passive else "not passive (passivity not required)")


def verification(r: Resolved) -> Verification:
    """The verification of ``r``'s model (the choice is :func:`~sea_tune.tuning.formulation.by_model`'s)."""
    return by_model(r, EXACT, SAMPLED)


EXACT = ExactVerification()
SAMPLED = SampledVerification()


def check_all(r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
    """Exact (or, on the sampled loop, proved) check of every constraint and of stability, for numeric gains."""
    return verification(r).check_all(r, gains)
