"""The float margin of the passivity certificate: ``min Re Z`` and where, made to agree with the exact verdict.

``min_re_z`` (the infimum of ``Re Z(jw)`` over ``w >= 0``) is estimated in
floating point from the stationary points of ``r/|D|^2``, the values at
``w = 0`` and ``w -> inf`` taken exactly; see :mod:`sea_tune.exact.passivity`
for how the estimate is kept from contradicting the verdict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .poly import abs2, is_zero_poly, peval, pgcd
from .rational import Q, QPoly, to_exact
from .roots import normalised, positive_real_roots, ratio_extrema, x_scale_pow2
from .sign import deflate, odd_multiplicity_part, sturm, trimmed_deriv

__all__ = ["agreeing_margin", "candidates", "float_positive_roots", "lowest_candidate", "qfloat"]

#: the float closest to zero, for a non-zero value below the float range (its sign kept)
_TINY = 5e-324


def qfloat(q: Any) -> float:
    """An exact rational as a float with its sign kept: +-inf beyond the float range, +-5e-324 for a non-zero below it."""
    try:
        f = float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf
    if f == 0.0 and q != 0:
        return _TINY if q > 0 else -_TINY
    return f


def float_positive_roots(p: QPoly) -> list[float]:
    """Positive real roots of an exact polynomial, located in floating point after exact rescaling."""
    e = x_scale_pow2(p)
    ps, _ = normalised(p, e)
    return sorted(math.ldexp(y, e) for y in positive_real_roots(ps))


def _ends(r: QPoly, d: QPoly) -> list[tuple[float, float]]:
    """Exact ``r/d`` as ``x -> 0+`` and as ``x -> inf``, rounded (see :func:`qfloat`)."""
    if is_zero_poly(r):
        return [(0.0, 0.0), (0.0, math.inf)]
    m = next(i for i, c in enumerate(r) if c != 0)
    k = next(i for i, c in enumerate(d) if c != 0)
    at_0 = 0.0 if m > k else qfloat(r[m] / d[k]) if m == k else (math.inf if r[m] * d[k] > 0 else -math.inf)
    nr, nd = len(r) - 1, len(d) - 1
    at_inf = 0.0 if nr < nd else qfloat(r[-1] / d[-1]) if nr == nd else (math.inf if r[-1] * d[-1] > 0 else -math.inf)
    return [(at_0, 0.0), (at_inf, math.inf)]


def _fits_float(exact_c: Sequence[Any], f: Sequence[float], lo: float = 0.0, hi: float = math.inf) -> bool:
    """``f = float(exact_c)`` kept each value's scale: none rounded to 0, and ``lo <= |f| < hi`` where non-zero."""
    return all(lo <= abs(x) < hi for x in f if x != 0.0) and all(c == 0 for c, x in zip(exact_c, f) if x == 0.0)


def candidates(r: QPoly, dq: QPoly, d2: QPoly | None) -> list[tuple[float, float]]:
    """Candidate minima ``(Re Z, x)`` of ``r/|D|^2`` on ``[0, inf]``: the ends and the stationary points.

    ``d2``, when given, replaces ``|D|^2`` (poles on the axis cancelled). The
    float route is taken when every coefficient fits a float with room for
    ``|D|^2``'s products. Otherwise the ends are taken exactly and the
    stationary points come from exact rationals normalised inside
    :func:`ratio_extrema`.
    """
    if d2 is None:
        try:
            rf, df = [float(c) for c in r], [float(c) for c in dq]
            if _fits_float(r, rf) and _fits_float(dq, df, 2.0**-480, 2.0**480):  # room for |D|^2's products
                cands = ratio_extrema(rf, abs2(df))
                if any(x == math.inf for _, x in cands):  # else the limit was lost to rounding
                    return cands
        except OverflowError:
            pass
        d2 = to_exact(abs2(dq))
    return _ends(r, d2) + [c for c in ratio_extrema(r, d2) if 0.0 < c[1] < math.inf]


def lowest_candidate(cands: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """The least candidate value and its x; a finite x is preferred where it ties with the limit at infinity."""
    best = min(c[0] for c in cands)
    tol = 1e-12 * max(1.0, abs(best)) if math.isfinite(best) else 0.0
    return best, min(c[1] for c in cands if c[0] <= best + tol)


def agreeing_margin(
    lowest: tuple[float, float], cands: list[tuple[float, float]], nonneg: bool, touches: bool,
    r_z: QPoly, d2_z: QPoly | None, r: QPoly, dq: QPoly,
) -> tuple[float, float]:
    """``(min Re Z, w)`` from the float candidates, made to agree with the exact verdict (see the module notes).

    ``lowest`` is :func:`lowest_candidate` of ``cands``. ``r_z/d2_z`` is ``Re Z`` with
    poles on the axis cancelled (``d2_z`` None: ``|D|^2``); ``r`` is the
    uncancelled test polynomial the verdict is about.
    """
    best, x = lowest
    if touches:
        xs = [] if is_zero_poly(r_z) else float_positive_roots(pgcd(r_z, trimmed_deriv(r_z)))
        return 0.0, math.sqrt(xs[0] if xs else x)
    if (best >= 0) == nonneg:
        return best + 0.0, math.sqrt(x)  # + 0.0: no -0.0 in the output
    # rounding gave the wrong sign: evaluate the candidates exactly
    d2 = to_exact(abs2(dq))
    den = d2 if d2_z is None else d2_z
    exact_cands = _ends(r_z, den)
    for _, xc in cands:
        if 0.0 < xc < math.inf and (dv := peval(den, Q(xc))) != 0:
            exact_cands.append((qfloat(peval(r_z, Q(xc)) / dv), xc))
    best, x = lowest_candidate(exact_cands)
    if (best >= 0) == nonneg:
        return best + 0.0, math.sqrt(x)
    return _negative_dip(r, d2)  # Re Z < 0 only where the float search did not look


def _halve(q: QPoly, iv: tuple[Any, Any]) -> tuple[Any, Any]:
    """The half of ``iv`` that holds its one simple root of ``q`` (a sign change); ``(m, m)`` if the midpoint is it."""
    a, b = iv
    mid = (a + b) / 2
    qm = peval(q, mid)
    if qm == 0:
        return mid, mid
    return (mid, b) if (qm > 0) == (peval(q, a) > 0) else (a, mid)


def _negative_dip(r: QPoly, d2: QPoly) -> tuple[float, float]:
    """A value < 0 of ``r/d2`` and its ``w``, for an ``r`` known (exactly) to be negative somewhere on ``(0, inf)``.

    ``r`` changes sign only at the roots of its odd-multiplicity part ``q``.
    They are isolated in ``(0, B)`` (``B`` a root bound) by bisection with
    Sturm counts. On the gap between two of them where ``r < 0`` (the sign of
    ``q``, times that of ``lc(r)``), the two roots are narrowed down so that
    the gap is nearly the whole dip, and ``r/d2`` is evaluated exactly at more
    points than ``r`` and ``d2`` have roots, so at least one value is negative.
    Only called when the float search missed the dip, which is rare.
    """
    p, _ = deflate(r, Q(0))
    q = odd_multiplicity_part(p)  # monic and square-free; sign(p) = sign(lc p) sign(q) off p's roots
    sign_lc = 1 if p[-1] > 0 else -1
    bound = 1 + max(abs(c) for c in q[:-1]) if len(q) > 1 else Q(1)  # Cauchy: every root below it
    isolated, stack = [], [(Q(0), bound)]
    while stack:
        a, b = stack.pop()
        count = sturm(q, a, b)[0]
        if count == 1:
            isolated.append((a, b))
        elif count > 1:
            mid = (a + b) / 2
            while peval(q, mid) == 0:  # split points must not be roots
                mid = (a + mid) / 2
            stack += [(a, mid), (mid, b)]
    isolated.sort()
    n = 2 * (len(r) + len(d2)) + 16
    for i in range(len(isolated) + 1):
        lo = isolated[i - 1][1] if i else Q(0)
        hi = isolated[i][0] if i < len(isolated) else None
        if sign_lc * peval(q, lo + 1 if hi is None else (lo + hi) / 2) >= 0:
            continue
        # narrow the bounding roots down until the gap [lo, hi] is most of the dip
        left, right = (isolated[i - 1] if i else None), (isolated[i] if hi is not None else None)
        while True:
            lo, hi = (left[1] if left else Q(0)), (right[0] if right else None)
            size = lo if hi is None else hi - lo  # the dip's width, or for (lo, inf) the scale of lo
            wide = [iv for iv in (left, right) if iv and iv[1] - iv[0] > size / 8]
            if not wide:
                break
            left = _halve(q, left) if left in wide else left
            right = _halve(q, right) if right in wide else right
        if hi is None:
            xs = [(lo if lo > 0 else Q(1)) * Q(2) ** k for k in range(-n if lo == 0 else 0, n)]
        else:
            xs = [lo + (hi - lo) * Q(k, n) for k in range(n + 1)]
        vals = [(peval(r, x) / dv, x) for x in xs if (dv := peval(d2, x)) != 0]
        val, x = min(vals)
        if val < 0:
            return qfloat(val), math.sqrt(qfloat(x))
    raise AssertionError("internal: no negative value of Re Z found although r < 0 somewhere")  # pragma: no cover

