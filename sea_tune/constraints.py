"""Tuning constraints as polynomial inequalities in ``x = w^2``, checked on a grid and exactly.

Every frequency-domain requirement of a tuning spec is a ratio of two
polynomials in ``x = w^2`` compared with a constant on a frequency band:
``a(x) - c b(x) >= 0`` (or ``<= 0``) for ``x`` in ``[x_lo, x_hi]``. The
polynomials are built by :func:`x_polys` from the closed loop, with the same
code for CasADi symbols (the NLP evaluates them on a grid) and for exact
rationals (:func:`verify` decides them exactly, with Sturm sequences).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ._exact import Q
from .controllers import ClosedLoopPolys
from .passivity import _q, nonnegative_on_interval
from .poly import Poly, abs2, peval, pmul, pscale, psub, ratio_extrema, re_product_conj

TWO_PI = 2.0 * math.pi


def x_polys(cl: ClosedLoopPolys, sensors: tuple[str, ...]) -> dict[str, Poly]:
    """The polynomials in ``x = w^2`` the constraints are made of (generic number type).

    ``h2n/h2d`` is ``|H|^2/|H(0)|^2``; ``zr/zd2`` is ``Re Z``; ``zn2/zd2`` is
    ``|Z|^2``; ``t2_<sensor>/zd2`` is ``|T|^2``; ``e2n/e2d`` is ``|1 - H|^2``.
    """
    n0, d0 = cl.h_num[0], cl.h_den[0]
    hn2, hd2 = abs2(cl.h_num), abs2(cl.h_den)
    out = {
        "h2n": pscale(hn2, d0 * d0),
        "h2d": pscale(hd2, n0 * n0),
        "zr": re_product_conj(cl.z_num, cl.char),
        "zn2": abs2(cl.z_num),
        "zd2": abs2(cl.char),
        "e2n": abs2(psub(cl.h_den, cl.h_num)),
        "e2d": hd2,
    }
    for s in sensors:
        out[f"t2_{s}"] = abs2(cl.t_num[s])
    return out


@dataclass(frozen=True)
class Constraint:
    """``a(x) - c b(x) (>= or <=) 0`` on ``[lo_hz, hi_hz]`` (``hi_hz = inf`` allowed).

    Attributes
    ----------
    name : str
        Identifier used in ``binding`` and in conflict reports.
    words : str
        The requirement in words, for reports.
    a, b : str
        Keys of :func:`x_polys` (``b`` may be ``"*"``-joined with a constant
        polynomial supplied in ``extra``).
    c : float
    sense : {">=", "<="}
    lo_hz, hi_hz : float
        Band; ``lo_hz == hi_hz`` is a single frequency.
    passivity_like : bool
        Normalise by ``|Z|`` rather than ``c b`` in the NLP (``c`` may be 0).
    extra_a, extra_b : tuple of float, optional
        Fixed polynomials (ascending, in x) multiplying ``a`` and ``b``: the
        reference curve of a tracking constraint.
    """

    name: str
    words: str
    a: str
    b: str
    c: float
    sense: str
    lo_hz: float
    hi_hz: float
    passivity_like: bool = False
    extra_a: tuple[Any, ...] | None = None
    extra_b: tuple[Any, ...] | None = None

    def polys(self, xp: Mapping[str, Poly], as_float: bool = False) -> tuple[Poly, Poly]:
        """``(a, b)`` for this constraint from :func:`x_polys` output.

        ``as_float`` converts the fixed reference polynomials to floats, for
        symbolic (CasADi) ``xp``.
        """
        a, b = xp[self.a], xp[self.b]
        conv = (lambda p: [float(c) for c in p]) if as_float else list  # noqa: E731
        if self.extra_a is not None:
            a = pmul(a, conv(self.extra_a))
        if self.extra_b is not None:
            b = pmul(b, conv(self.extra_b))
        return a, b

    @property
    def point(self) -> bool:
        return self.lo_hz == self.hi_hz


@dataclass(frozen=True)
class Check:
    """Outcome of the exact check of one constraint.

    ``slack`` is the normalised distance to the bound (>= 0 when met; for a
    passivity constraint the minimum of ``cos(phase Z)``); ``violations`` are
    frequencies (Hz) where it is violated, for the next round of the grid.
    """

    name: str
    ok: bool
    slack: float
    violations: tuple[float, ...]


def verify(con: Constraint, xp_exact: Mapping[str, Poly]) -> Check:
    """Decide one constraint exactly on its band, and measure its slack."""
    a, b = (_q(p) for p in con.polys(xp_exact))
    qc = Q(con.c)
    p = psub(a, [qc * x for x in b]) if con.sense == ">=" else psub([qc * x for x in b], a)
    x_lo, x_hi = (TWO_PI * con.lo_hz) ** 2, (TWO_PI * con.hi_hz) ** 2
    if con.point:
        ok = peval(_q(p), Q(x_lo)) >= 0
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
    den = peval(_q(b), qx)
    return float(peval(_q(a), qx) / den) if den != 0 else math.inf
