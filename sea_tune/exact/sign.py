"""Exact sign decisions on real polynomials: Routh-Hurwitz, and non-negativity on an interval (Sturm).

Coefficients are taken exactly, in GMP rationals: floats at their binary
values, ints and Fractions as they are. ``r >= 0`` on an interval is decided
from Sturm's theorem on the odd-multiplicity part of ``r`` (Yun's square-free
factorisation [1]_), so a touching (double) root counts as non-negative.

References
----------
.. [1] D. Y. Y. Yun, "On square-free decomposition algorithms", SYMSAC 1976.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..errors import ParameterError
from .poly import is_zero_poly, pderiv, pdivmod, peval, pgcd, pmul, psub, routh_column, trim
from .rational import Q, QPoly, exact, to_exact

__all__ = ["is_hurwitz", "nonnegative_on_halfline", "nonnegative_on_interval"]


def trimmed_deriv(a: QPoly) -> QPoly:
    """The derivative of an exact polynomial, trimmed."""
    return trim(pderiv(a))


def trimmed_sub(a: QPoly, b: QPoly) -> QPoly:
    """``a - b`` for exact polynomials, trimmed."""
    return trim(psub(a, b))


def _sign_changes(vals: Sequence[Any]) -> int:
    """Sign changes along a sequence, zeros skipped."""
    s = [v for v in vals if v != 0]
    return sum(1 for x, y in zip(s, s[1:]) if (x > 0) != (y > 0))


def sturm(p: QPoly, lo: Any, hi: Any | None) -> tuple[int, bool]:
    """Distinct real roots of ``p`` in ``(lo, hi)`` (``hi=None``: infinity), and whether ``p`` is square-free.

    Requires ``p(lo) != 0`` and ``p(hi) != 0``.
    The remainder chain ends at ``gcd(p, p')``: a constant means every root is simple.
    """
    if len(p) <= 1:
        return 0, True
    seq = [p, trimmed_deriv(p)]
    while len(seq[-1]) > 1:
        rem = pdivmod(seq[-2], seq[-1])[1]
        if is_zero_poly(rem):
            break
        scale = abs(rem[-1])  # a positive constant keeps the numbers small; only signs matter
        seq.append([-c / scale for c in rem])
    at_lo = [peval(q, lo) for q in seq]
    at_hi = [q[-1] for q in seq] if hi is None else [peval(q, hi) for q in seq]
    return _sign_changes(at_lo) - _sign_changes(at_hi), len(seq[-1]) == 1


def deflate(p: QPoly, c: Any) -> tuple[QPoly, int]:
    """Divide out ``(x - c)^m`` with the largest m; returns the quotient and m."""
    m = 0
    while len(p) > 1 and peval(p, c) == 0:
        p = pdivmod(p, [-c, Q(1)])[0]
        m += 1
    return p, m


def odd_multiplicity_part(p: QPoly) -> QPoly:
    """Product of the square-free factors of odd multiplicity (Yun's algorithm)."""
    dp = trimmed_deriv(p)
    if is_zero_poly(dp):
        return [Q(1)]
    a = pgcd(p, dp)
    b = pdivmod(p, a)[0]
    c = pdivmod(dp, a)[0]
    d = trimmed_sub(c, trimmed_deriv(b))
    out, i = [Q(1)], 1
    while len(b) > 1:
        f = pgcd(b, d)
        if i % 2 == 1:
            out = trim(pmul(out, f))
        b = pdivmod(b, f)[0]
        c = pdivmod(d, f)[0]
        d = trimmed_sub(c, trimmed_deriv(b))
        i += 1
    return out


def squarefree_part(p: QPoly) -> QPoly:
    """``p / gcd(p, p')``: every root of ``p`` once (exact)."""
    dp = trimmed_deriv(p)
    if is_zero_poly(dp):
        return trim(list(p))
    return trim(pdivmod(p, pgcd(p, dp))[0])


def exact_polynomial(c: Sequence[float | Any], what: str) -> QPoly:
    """Exact, trimmed coefficients of a non-empty polynomial; ParameterError naming ``what`` otherwise."""
    p = to_exact(c, what)
    if not p:
        raise ParameterError(f"{what} is empty; give its coefficients in ascending powers ([0] for the zero polynomial)")
    return p


def routh_hurwitz(a: QPoly) -> bool:
    """Routh-Hurwitz on exact, trimmed, non-empty coefficients."""
    if len(a) < 2:
        return a[0] != 0
    if a[-1] < 0:
        a = [-c for c in a]
    if any(c <= 0 for c in a):  # necessary condition, and exact zero means a root on or right of the axis
        return False
    try:
        return all(c > 0 for c in routh_column(a))
    except ZeroDivisionError:  # a zero pivot: a root on the imaginary axis, or a symmetric pair
        return False


def is_hurwitz(den: Sequence[float | Any]) -> bool:
    """Exact Routh-Hurwitz test of a real polynomial (ascending coefficients).

    Floats are taken at their binary values, ints and Fractions exactly. A
    non-zero constant is Hurwitz (no roots); the zero polynomial is not.

    Raises
    ------
    ParameterError
        For an empty sequence, or a coefficient that is not a finite real number.
    """
    return routh_hurwitz(exact_polynomial(den, "is_hurwitz: den"))


def decide_nonnegative(p: QPoly, qlo: Any, qhi: Any | None, probes: Sequence[float]) -> tuple[bool, bool]:
    """:func:`nonnegative_on_interval` on exact, trimmed ``p`` and exact end points."""
    if is_zero_poly(p):
        return True, True
    p, _ = deflate(p, qlo)  # (x - lo)^m > 0 inside the interval
    flip = False
    if qhi is not None:
        p, m_hi = deflate(p, qhi)
        flip = m_hi % 2 == 1  # (x - hi)^m < 0 inside the interval for odd m
    sign = -1 if flip else 1  # sign of r / p inside the interval
    if sign * peval(p, qlo) < 0:
        return False, False
    count, squarefree = sturm(p, qlo, qhi)
    if count == 0:
        return True, False
    if squarefree:  # a simple root inside: r changes sign there
        return False, False
    for x in probes:
        if not (0.0 < x < math.inf):
            continue
        qx = Q(float(x))
        if qlo < qx and (qhi is None or qx < qhi) and sign * peval(p, qx) < 0:
            return False, False
    nonneg = sturm(odd_multiplicity_part(p), qlo, qhi)[0] == 0
    return nonneg, nonneg


def nonnegative_on_interval(
    r: Sequence[float | Any], lo: float | Any = 0, hi: float | Any | None = None, probes: Sequence[float] = ()
) -> tuple[bool, bool]:
    """Decide ``r(x) >= 0`` for all ``x`` in ``[lo, hi]`` exactly (``hi=None`` or ``inf``: infinity).

    Roots at the end points are divided out; then no root of odd
    multiplicity in ``(lo, hi)`` (Sturm's theorem on the odd-multiplicity part
    from Yun's square-free factorisation) means ``r`` keeps one sign there,
    read off at ``lo``. ``probes`` are points (for example a numerical
    minimum) where an exact ``r < 0`` is a witness that settles the answer
    quickly; they never change the verdict, only its cost. Coefficients and
    end points are taken exactly (floats at their binary values).

    Returns
    -------
    nonnegative : bool
    touches : bool
        When nonnegative: whether ``r`` reaches zero inside ``(lo, hi)`` (a
        root of even multiplicity), or is the zero polynomial. False otherwise.

    Raises
    ------
    ParameterError
        For an empty ``r``, a coefficient or end point that is not a finite
        real number, or ``lo > hi``.
    """
    p = exact_polynomial(r, "nonnegative_on_interval: r")
    qlo = exact(lo, "nonnegative_on_interval: lo")
    qhi = None if hi is None or hi == math.inf else exact(hi, "nonnegative_on_interval: hi")
    if qhi is not None and not qlo <= qhi:
        raise ParameterError(f"nonnegative_on_interval: interval [{float(qlo)}, {float(qhi)}] has lo > hi; swap them")
    return decide_nonnegative(p, qlo, qhi, probes)


def nonnegative_on_halfline(r: Sequence[float | Any], probes: Sequence[float] = ()) -> tuple[bool, bool]:
    """Decide ``r(x) >= 0`` for all ``x >= 0`` exactly; see :func:`nonnegative_on_interval`."""
    return nonnegative_on_interval(r, 0, None, probes)
