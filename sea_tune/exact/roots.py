"""Floating-point root finding and extrema of polynomial ratios in ``x = w**2``.

These locate margins and crossings quickly; every verdict that matters is
then decided exactly (:mod:`sea_tune.exact.sign`, :mod:`sea_tune.exact.passivity`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .poly import peval
from .rational import Q


def _log2_abs(c: Any) -> int:
    """log2|c| to within 1, for a nonzero float or exact rational, without overflow."""
    if isinstance(c, float):
        return math.frexp(c)[1]
    q = Q(c)
    return abs(q.numerator).bit_length() - q.denominator.bit_length()


def x_scale_pow2(p: Sequence[Any]) -> int:
    """Exponent e such that ``2**e`` is near the geometric mean of the root magnitudes of ``p``."""
    nz = [i for i, c in enumerate(p) if c != 0]
    if len(nz) < 2:
        return 0
    lo, hi = nz[0], nz[-1]
    return round((_log2_abs(p[lo]) - _log2_abs(p[hi])) / (hi - lo))


def normalised(p: Sequence[Any], e: int) -> tuple[list[float], float]:
    """``p(2**e * y)`` as floats scaled to max |coef| = 1, and log2 of the removed factor.

    Powers of two scale floats exactly, so the float route is taken when the
    coefficients fit; exact rationals are the fallback for extreme ones.
    """
    q = list(p)
    while len(q) > 1 and q[-1] == 0:
        q.pop()
    try:
        f = [math.ldexp(float(c), e * i) for i, c in enumerate(q)]
        if all(math.isfinite(x) and (x != 0.0 or c == 0) for x, c in zip(f, q)):
            big = max((abs(x) for x in f), default=0.0)
            if big == 0.0:
                return [0.0], 0.0
            k = math.frexp(big)[1]
            return [math.ldexp(x, -k) for x in f], float(k)
    except OverflowError:
        pass
    qq = [Q(c) * (Q(2) ** (e * i)) for i, c in enumerate(q)]
    nz = [c for c in qq if c != 0]
    if not nz:
        return [0.0], 0.0
    k = max(_log2_abs(c) for c in nz)
    scale = Q(2) ** k if k >= 0 else 1 / Q(2) ** (-k)
    return [float(c / scale) for c in qq], float(k)


def ldexp_sat(v: float, k: int) -> float:
    """``v * 2**k``, saturating to +-inf where :func:`math.ldexp` would raise OverflowError."""
    try:
        return math.ldexp(v, k)
    except OverflowError:
        return math.copysign(math.inf, v)


def positive_real_roots(p: Sequence[float]) -> list[float]:
    """Positive real roots of a float polynomial (ascending), sorted."""
    q = [float(c) for c in p]
    if not all(math.isfinite(c) for c in q):
        return []
    big = max((abs(c) for c in q), default=0.0)
    # leading coefficients 1e-100 below the rest only carry roots beyond ~1e100
    while len(q) > 1 and abs(q[-1]) <= 1e-100 * big:
        q.pop()
    while len(q) > 1 and q[0] == 0.0:  # roots at 0 are not positive
        q.pop(0)
    if len(q) < 2:
        return []
    if len(q) == 2:
        x = -q[0] / q[1]
        return [x] if x > 0 else []
    if len(q) == 3:  # the quadratic formula, in its cancellation-free form
        c, b_, a_ = q
        disc = b_ * b_ - 4 * a_ * c
        if disc < 0:
            return []
        t = -0.5 * (b_ + math.copysign(math.sqrt(disc), b_))
        xs = [t / a_] + ([c / t] if t != 0 else [])
        return sorted(x for x in xs if x > 0)
    # companion matrix eigenvalues, as np.roots does, without its input handling
    n = len(q) - 1
    comp = np.zeros((n, n))
    comp[0, :] = [-c / q[-1] for c in q[-2::-1]]
    if n > 1:
        comp[np.arange(1, n), np.arange(n - 1)] = 1.0
    rts = np.linalg.eigvals(comp)
    keep = (np.abs(rts.imag) <= 1e-7 * np.maximum(1.0, np.abs(rts))) & (rts.real > 0)
    return sorted(float(x) for x in rts[keep].real)


def _first_nonzero(p: Sequence[float]) -> float:
    return next((c for c in p if c != 0.0), 0.0)


def ratio_extrema(n: Sequence[Any], d: Sequence[Any]) -> list[tuple[float, float]]:
    """Candidate extrema of ``n(x)/d(x)`` on ``[0, inf]`` as ``(value, x)`` pairs.

    The candidates are ``x = 0`` (if ``d(0) != 0``), every stationary point in
    ``(0, inf)`` and the limit ``x -> inf`` (``x = inf``). The variable is
    rescaled by a power of two near the root scale of ``d``, and each
    polynomial normalised, in exact arithmetic, so that the stationarity
    polynomial is well conditioned and nothing overflows.
    """
    # divide out common powers of x, so that x -> 0 is a finite limit where it exists
    m = 0
    while m < min(len(n), len(d)) - 1 and n[m] == 0 and d[m] == 0:
        m += 1
    n, d = list(n[m:]), list(d[m:])
    e = x_scale_pow2(d)
    ns, kn = normalised(n, e)
    ds, kd = normalised(d, e)
    g = int(kn - kd)  # value = 2**g * ns/ds; scaled at the end, saturating, so nothing overflows midway
    out: list[tuple[float, float]] = []
    if ds[0] != 0.0:
        out.append((ldexp_sat(ns[0] / ds[0], g), 0.0))
    elif ns[0] != 0.0:
        out.append((math.inf if ns[0] * _first_nonzero(ds) > 0 else -math.inf, 0.0))
    if len(ns) < len(ds):
        lim = 0.0
    elif ns[-1] == 0.0 or ds[-1] == 0.0:
        lim = math.nan  # a leading coefficient rounded to 0 (below the float range): no float limit
    elif len(ns) == len(ds):
        lim = ldexp_sat(ns[-1] / ds[-1], g)
    else:
        lim = math.inf if ns[-1] > 0 else -math.inf
    out.append((lim, math.inf))
    # stationarity n'd - nd' = sum over i, j of (i - j) n_i d_j y^(i+j-1), in one pass
    w = [0.0] * max(1, len(ns) + len(ds) - 2)
    for i, ni in enumerate(ns):
        if ni:
            for j, dj in enumerate(ds):
                if i != j:
                    w[i + j - 1] += (i - j) * ni * dj
    for ys in positive_real_roots(w):
        dv = peval(ds, ys)
        if dv != 0.0:
            out.append((ldexp_sat(peval(ns, ys) / dv, g), ldexp_sat(ys, e)))
    return [c for c in out if not math.isnan(c[0])]
