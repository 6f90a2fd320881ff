"""Exact passivity certificate for a rational impedance, and exact sign decisions.

What "passive" means
--------------------
``Z = N/D`` is certified passive iff

1. ``D``, as given (no cancellation with ``N``), is Hurwitz: every finite pole
   is in the open left half-plane ("stable");
2. ``Z`` has at most a simple pole at infinity, with a positive residue:
   ``deg N <= deg D``, or ``deg N = deg D + 1`` with ``N_lead / D_lead > 0``
   (``Z ~ c s``, ``c > 0``);
3. ``r(x) = Re[N(jw) D(-jw)]``, a polynomial in ``x = w^2`` with the sign of
   ``Re Z(jw)``, is non-negative on ``[0, inf)``.

So the verdict is "positive real with every finite pole in the open left
half-plane" [1]_. Positive realness alone also allows simple poles on the
imaginary axis with positive residues (a capacitor, ``Z = 1/s``); for a
closed-loop impedance such a pole is marginal stability, and it is reported as
"not passive: not stable". Condition 2 matters only for an improper ``Z``:
``Re Z(jw) >= 0`` holds for ``-s``, ``1 - s`` and ``s^3``, none of them
positive real. For a proper ``Z`` it follows from 1 and 3.

How it is decided
-----------------
Exactly, in GMP rationals, on the coefficients as given: floats at their
binary values, ints and Fractions as they are (no rounding, any size):

* Hurwitz: Routh's first column is all positive;
* ``r >= 0``: the leading coefficient is positive and no root of odd
  multiplicity lies in ``(0, inf)``; roots are counted by Sturm's theorem on
  the odd-multiplicity part from Yun's square-free factorisation [2]_. A
  touching (double) root is therefore passive, and ``Z(0) = 0`` is handled by
  removing the factor ``x^m`` first.

No frequency grid is involved, and the scale of the coefficients does not
matter (1e-300 and 1e300 together are fine).

The margin
----------
``min_re_z`` (the infimum of ``Re Z(jw)`` over ``w >= 0``) and where it is
reached are then estimated in floating point from the stationary points of
``r/|D|^2``, with the values at ``w = 0`` and ``w -> inf`` taken exactly. The
estimate never contradicts the exact verdict:

* ``min_re_z >= 0`` if and only if ``nonnegative_real_part``;
* ``touches_zero`` implies ``min_re_z == 0.0``, at a touching frequency.

Where rounding gives the float estimate the wrong sign (near a touching
minimum), the candidates are re-evaluated exactly; where ``Re Z < 0`` only on
an interval too narrow for the float search, that interval is isolated exactly
(Sturm) and ``min_re_z`` is the least exact value of ``Re Z`` sampled in it (an
upper bound of the infimum). So the sign is exact and the magnitude a float
estimate. Values beyond the float range saturate to ``+-inf``; a non-zero value
below it is reported as ``+-5e-324``, never as 0. An improper ``Z`` whose real
part grows without bound (``s^4 + 1``) has its minimum at a finite frequency,
reported as such, and ``reason`` says why it is not passive (condition 2).
Near a pole on the imaginary axis (not stable) ``Re Z`` may be unbounded; the
margin then reports a value found away from the pole, with the right sign.

References
----------
.. [1] B. D. O. Anderson, S. Vongpanitlerd, *Network Analysis and Synthesis*,
   Prentice-Hall, 1973, Sec. 5.1 (positive-real tests).
.. [2] D. Y. Y. Yun, "On square-free decomposition algorithms", SYMSAC 1976.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from ..units import TWO_PI
from .poly import abs2, is_zero_poly, jw_split, pderiv, pdivmod, peval, pgcd, pmul, psub, re_product_conj, routh_column, trim
from .rational import Q, QPoly, exact, to_exact
from .roots import normalised, positive_real_roots, ratio_extrema, x_scale_pow2

#: the float closest to zero, for a non-zero value below the float range (its sign kept)
_TINY = 5e-324


def _deriv(a: QPoly) -> QPoly:
    return trim(pderiv(a))


def _sub(a: QPoly, b: QPoly) -> QPoly:
    return trim(psub(a, b))


def _sign_changes(vals: Sequence[Any]) -> int:
    s = [v for v in vals if v != 0]
    return sum(1 for x, y in zip(s, s[1:]) if (x > 0) != (y > 0))


def _sturm(p: QPoly, lo: Any, hi: Any | None) -> tuple[int, bool]:
    """Distinct real roots of ``p`` in ``(lo, hi)`` (``hi=None``: infinity), and whether ``p`` is square-free.

    Requires ``p(lo) != 0`` and ``p(hi) != 0``.
    The remainder chain ends at ``gcd(p, p')``: a constant means every root is simple.
    """
    if len(p) <= 1:
        return 0, True
    seq = [p, _deriv(p)]
    while len(seq[-1]) > 1:
        rem = pdivmod(seq[-2], seq[-1])[1]
        if is_zero_poly(rem):
            break
        scale = abs(rem[-1])  # a positive constant keeps the numbers small; only signs matter
        seq.append([-c / scale for c in rem])
    at_lo = [peval(q, lo) for q in seq]
    at_hi = [q[-1] for q in seq] if hi is None else [peval(q, hi) for q in seq]
    return _sign_changes(at_lo) - _sign_changes(at_hi), len(seq[-1]) == 1


def _deflate(p: QPoly, c: Any) -> tuple[QPoly, int]:
    """Divide out ``(x - c)^m`` with the largest m; returns the quotient and m."""
    m = 0
    while len(p) > 1 and peval(p, c) == 0:
        p = pdivmod(p, [-c, Q(1)])[0]
        m += 1
    return p, m


def _odd_multiplicity_part(p: QPoly) -> QPoly:
    """Product of the square-free factors of odd multiplicity (Yun's algorithm)."""
    dp = _deriv(p)
    if is_zero_poly(dp):
        return [Q(1)]
    a = pgcd(p, dp)
    b = pdivmod(p, a)[0]
    c = pdivmod(dp, a)[0]
    d = _sub(c, _deriv(b))
    out, i = [Q(1)], 1
    while len(b) > 1:
        f = pgcd(b, d)
        if i % 2 == 1:
            out = trim(pmul(out, f))
        b = pdivmod(b, f)[0]
        c = pdivmod(d, f)[0]
        d = _sub(c, _deriv(b))
        i += 1
    return out


def _polynomial(c: Sequence[float | Any], what: str) -> QPoly:
    """Exact, trimmed coefficients of a non-empty polynomial; ParameterError naming ``what`` otherwise."""
    p = to_exact(c, what)
    if not p:
        raise ParameterError(f"{what} is empty; give its coefficients in ascending powers ([0] for the zero polynomial)")
    return p


def _hurwitz(a: QPoly) -> bool:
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
    return _hurwitz(_polynomial(den, "is_hurwitz: den"))


def _decide(p: QPoly, qlo: Any, qhi: Any | None, probes: Sequence[float]) -> tuple[bool, bool]:
    """:func:`nonnegative_on_interval` on exact, trimmed ``p`` and exact end points."""
    if is_zero_poly(p):
        return True, True
    p, _ = _deflate(p, qlo)  # (x - lo)^m > 0 inside the interval
    flip = False
    if qhi is not None:
        p, m_hi = _deflate(p, qhi)
        flip = m_hi % 2 == 1  # (x - hi)^m < 0 inside the interval for odd m
    sign = -1 if flip else 1  # sign of r / p inside the interval
    if sign * peval(p, qlo) < 0:
        return False, False
    count, squarefree = _sturm(p, qlo, qhi)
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
    nonneg = _sturm(_odd_multiplicity_part(p), qlo, qhi)[0] == 0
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
    p = _polynomial(r, "nonnegative_on_interval: r")
    qlo = exact(lo, "nonnegative_on_interval: lo")
    qhi = None if hi is None or hi == math.inf else exact(hi, "nonnegative_on_interval: hi")
    if qhi is not None and not qlo <= qhi:
        raise ParameterError(f"nonnegative_on_interval: interval [{float(qlo)}, {float(qhi)}] has lo > hi; swap them")
    return _decide(p, qlo, qhi, probes)


def nonnegative_on_halfline(r: Sequence[float | Any], probes: Sequence[float] = ()) -> tuple[bool, bool]:
    """Decide ``r(x) >= 0`` for all ``x >= 0`` exactly; see :func:`nonnegative_on_interval`."""
    return nonnegative_on_interval(r, 0, None, probes)


# ------------------------------------------------------------------- certificate


@dataclass(frozen=True)
class PassivityCertificate:
    """Exact passivity verdict for ``Z = N/D`` and its margin.

    Attributes
    ----------
    passive : bool
        Positive real with every finite pole in the open left half-plane
        (exact): ``stable``, ``nonnegative_real_part``, and at most a simple
        pole at infinity with a positive residue. For an improper ``Z``
        (``deg N > deg D``) the last condition can fail on its own
        (``passive`` False with the other two True); ``reason`` then says so.
    stable : bool
        ``D`` Hurwitz (exact).
    nonnegative_real_part : bool
        ``Re Z(jw) >= 0`` for every real ``w`` where ``Z(jw)`` is finite (exact).
    touches_zero : bool
        ``Re Z`` reaches zero at some ``0 < w < inf`` where ``Z(jw)`` is
        finite (marginally passive there), or is zero for every ``w``.
    min_re_z : float
        Infimum of ``Re Z(jw)`` over ``w >= 0``, N m s/rad; a float estimate
        whose sign always agrees with ``nonnegative_real_part`` (see the
        module notes). NaN with ``margin=False``.
    min_re_z_hz : float
        Where it is reached, Hz; ``inf`` when only approached as ``w -> inf``.
        NaN with ``margin=False``.
    reason : str
        One sentence explaining the verdict; for a failure, the condition that failed.
    """

    passive: bool
    stable: bool
    nonnegative_real_part: bool
    touches_zero: bool
    min_re_z: float
    min_re_z_hz: float
    reason: str

    @property
    def band_hz(self) -> tuple[float, float]:
        """The band the verdict covers, Hz: every frequency (as the sampled loop's verdict names its band)."""
        return (0.0, math.inf)

    @property
    def first_nonpassive_hz(self) -> None:
        """None: no frequency lies above the band (as the sampled loop's verdict reports one)."""
        return None


def certify(num: Sequence[float | Any], den: Sequence[float | Any], *, margin: bool = True) -> PassivityCertificate:
    """Certify the passivity of ``Z = num/den`` exactly (no frequency grid).

    The verdict is exact for the coefficients as given: floats are taken at
    their exact binary values, ints (of any size) and Fractions exactly.
    Rounding in *computing* float coefficients can break structural
    cancellations (a zero coefficient becoming 1e-32), so to certify a
    controller use :func:`certify_controller`, which builds the closed loop in
    exact arithmetic from the parameters. See the module notes for what
    "passive" means here and how the margin relates to the verdict.

    Parameters
    ----------
    num, den : sequence of float, int, Fraction or exact rational
        Ascending coefficients of the numerator and denominator of Z(s)
        (Z in N m s/rad); zero leading coefficients are dropped.
    margin : bool
        Also locate ``min Re Z`` (floating point, about half the cost); with
        False only the exact verdict is computed and the margin fields are NaN.

    Raises
    ------
    ParameterError
        For an empty sequence, a zero denominator, or a coefficient that is
        not a finite real number (NaN, inf, a bool, a complex number, a string).
    """
    nq = _polynomial(num, "certify: numerator")
    dq = _polynomial(den, "certify: denominator")
    if is_zero_poly(dq):
        raise ParameterError("certify: denominator is the zero polynomial (every coefficient is 0); Z = num/den is undefined")
    stable = _hurwitz(dq)
    at_infinity = _pole_at_infinity(nq, dq)
    r = to_exact(re_product_conj(nq, dq))
    # poles on the imaginary axis are roots of r and |D|^2 alike: cancel them where Re Z is measured
    r_z, d2_z = _cancel_axis_poles(r, dq) if margin and not stable else (r, None)
    cands = _candidates(r_z, dq, d2_z) if margin else []
    lowest = _lowest(cands) if margin else (math.nan, math.nan)
    nonneg, touches = _decide(r, Q(0), None, (lowest[1],))
    if touches and not stable:  # r's root may be a pole on the axis: does Re Z itself reach 0?
        if not margin:
            r_z, d2_z = _cancel_axis_poles(r, dq)
        if r_z is not r:
            touches = _decide(r_z, Q(0), None, ())[1]
    if margin:
        min_re, w_min = _agreeing_margin(lowest, cands, nonneg, touches, r_z, d2_z, r, dq)
    else:
        min_re, w_min = math.nan, math.nan
    hz = w_min / TWO_PI
    if not stable:
        reason = f"not passive: {_instability(dq)}"
    elif at_infinity:
        reason = f"not passive: {at_infinity}"
    elif not nonneg:
        reason = f"not passive: Re Z < 0, min {min_re:.4g} N m s/rad at {hz:.4g} Hz" if margin else "not passive: Re Z < 0 somewhere"
    elif is_zero_poly(r):
        reason = "marginally passive: lossless, Re Z(jw) = 0 for all w"
    elif touches:
        reason = f"marginally passive: Re Z touches 0 at {hz:.4g} Hz" if margin else "marginally passive: Re Z touches 0"
    elif len(nq) > len(dq):
        reason = f"passive: stable, Re Z(jw) >= 0 for all w, and Z ~ {_qfloat(nq[-1] / dq[-1]):.4g} s at infinity"
    else:
        reason = "passive: stable and Re Z(jw) >= 0 for all w"
    return PassivityCertificate(
        passive=stable and at_infinity is None and nonneg,
        stable=stable,
        nonnegative_real_part=nonneg,
        touches_zero=touches,
        min_re_z=float(min_re),
        min_re_z_hz=float(hz),
        reason=reason,
    )


def _pole_at_infinity(nq: QPoly, dq: QPoly) -> str | None:
    """Why ``Z = nq/dq`` cannot be positive real at ``s -> inf``, or None if it can."""
    k = len(nq) - len(dq)  # Z ~ c s^k
    if k <= 0 or is_zero_poly(nq):
        return None
    if k >= 2:
        return f"Z grows like s^{k} at infinity; a positive-real Z has at most a simple pole there (Z ~ c s, c > 0)"
    c = nq[-1] / dq[-1]
    if c < 0:
        return f"Z ~ {_qfloat(c):.4g} s at infinity, a pole with a negative residue; a positive-real Z ~ c s needs c > 0"
    return None


def _instability(dq: QPoly) -> str:
    """Words for a denominator that is not Hurwitz: a root on the imaginary axis, or the closed loop is unstable."""
    if dq[0] == 0:
        return "a pole at s = 0 on the imaginary axis; passive here requires every finite pole in the open left half-plane"
    a, b = (to_exact(p) for p in jw_split(dq))
    g = pgcd(a, b)  # D(jw) = A(w^2) + j w B(w^2) = 0 with w > 0 needs a common positive root of A and B
    if len(g) > 1 and _sturm(g, Q(0), None)[0] > 0:
        xs = _float_positive_roots(g)
        at = f" at {math.sqrt(xs[0]) / TWO_PI:.4g} Hz" if xs else ""
        return f"a pole on the imaginary axis{at}; passive here requires every finite pole in the open left half-plane"
    return "the closed loop is unstable (denominator not Hurwitz)"


def _cancel_axis_poles(r: QPoly, dq: QPoly) -> tuple[QPoly, QPoly | None]:
    """``r / g`` and ``|D|^2 / g`` with ``g = gcd(r, |D|^2)``; ``(r, None)`` when there is nothing to cancel."""
    if is_zero_poly(r):
        return r, None
    d2 = to_exact(abs2(dq))
    g = pgcd(r, d2)
    if len(g) == 1:
        return r, None
    return pdivmod(r, g)[0], pdivmod(d2, g)[0]


# ---------------------------------------------------------------- the margin


def _qfloat(q: Any) -> float:
    """An exact rational as a float with its sign kept: +-inf beyond the float range, +-5e-324 for a non-zero below it."""
    try:
        f = float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf
    if f == 0.0 and q != 0:
        return _TINY if q > 0 else -_TINY
    return f


def _float_positive_roots(p: QPoly) -> list[float]:
    """Positive real roots of an exact polynomial, located in floating point after exact rescaling."""
    e = x_scale_pow2(p)
    ps, _ = normalised(p, e)
    return sorted(math.ldexp(y, e) for y in positive_real_roots(ps))


def _ends(r: QPoly, d: QPoly) -> list[tuple[float, float]]:
    """Exact ``r/d`` as ``x -> 0+`` and as ``x -> inf``, rounded (see :func:`_qfloat`)."""
    if is_zero_poly(r):
        return [(0.0, 0.0), (0.0, math.inf)]
    m = next(i for i, c in enumerate(r) if c != 0)
    k = next(i for i, c in enumerate(d) if c != 0)
    at_0 = 0.0 if m > k else _qfloat(r[m] / d[k]) if m == k else (math.inf if r[m] * d[k] > 0 else -math.inf)
    nr, nd = len(r) - 1, len(d) - 1
    at_inf = 0.0 if nr < nd else _qfloat(r[-1] / d[-1]) if nr == nd else (math.inf if r[-1] * d[-1] > 0 else -math.inf)
    return [(at_0, 0.0), (at_inf, math.inf)]


def _fits_float(exact_c: Sequence[Any], f: Sequence[float], lo: float = 0.0, hi: float = math.inf) -> bool:
    """``f = float(exact_c)`` kept each value's scale: none rounded to 0, and ``lo <= |f| < hi`` where non-zero."""
    return all(lo <= abs(x) < hi for x in f if x != 0.0) and all(c == 0 for c, x in zip(exact_c, f) if x == 0.0)


def _candidates(r: QPoly, dq: QPoly, d2: QPoly | None) -> list[tuple[float, float]]:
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


def _lowest(cands: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """The least candidate value and its x; a finite x is preferred where it ties with the limit at infinity."""
    best = min(c[0] for c in cands)
    tol = 1e-12 * max(1.0, abs(best)) if math.isfinite(best) else 0.0
    return best, min(c[1] for c in cands if c[0] <= best + tol)


def _agreeing_margin(
    lowest: tuple[float, float], cands: list[tuple[float, float]], nonneg: bool, touches: bool,
    r_z: QPoly, d2_z: QPoly | None, r: QPoly, dq: QPoly,
) -> tuple[float, float]:
    """``(min Re Z, w)`` from the float candidates, made to agree with the exact verdict (see the module notes).

    ``lowest`` is :func:`_lowest` of ``cands``. ``r_z/d2_z`` is ``Re Z`` with
    poles on the axis cancelled (``d2_z`` None: ``|D|^2``); ``r`` is the
    uncancelled test polynomial the verdict is about.
    """
    best, x = lowest
    if touches:
        xs = [] if is_zero_poly(r_z) else _float_positive_roots(pgcd(r_z, _deriv(r_z)))
        return 0.0, math.sqrt(xs[0] if xs else x)
    if (best >= 0) == nonneg:
        return best + 0.0, math.sqrt(x)  # + 0.0: no -0.0 in the output
    # rounding gave the wrong sign: evaluate the candidates exactly
    d2 = to_exact(abs2(dq))
    den = d2 if d2_z is None else d2_z
    exact_cands = _ends(r_z, den)
    for _, xc in cands:
        if 0.0 < xc < math.inf and (dv := peval(den, Q(xc))) != 0:
            exact_cands.append((_qfloat(peval(r_z, Q(xc)) / dv), xc))
    best, x = _lowest(exact_cands)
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
    p, _ = _deflate(r, Q(0))
    q = _odd_multiplicity_part(p)  # monic and square-free; sign(p) = sign(lc p) sign(q) off p's roots
    sign_lc = 1 if p[-1] > 0 else -1
    bound = 1 + max(abs(c) for c in q[:-1]) if len(q) > 1 else Q(1)  # Cauchy: every root below it
    isolated, stack = [], [(Q(0), bound)]
    while stack:
        a, b = stack.pop()
        count = _sturm(q, a, b)[0]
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
            return _qfloat(val), math.sqrt(_qfloat(x))
    raise AssertionError("internal: no negative value of Re Z found although r < 0 somewhere")  # pragma: no cover


# ------------------------------------------------- largest passive shift


def _alpha_from_ab(a: QPoly, b: QPoly) -> float:
    """``inf { a(x)/b(x) : x >= 0, b(x) > 0 }`` for exact polynomials in x (ascending)."""
    m = 0  # strip common powers of x so that the limit x -> 0 is a finite ratio
    while m < min(len(a), len(b)) - 1 and a[m] == 0 and b[m] == 0:
        m += 1
    a, b = trim(list(a[m:])), trim(list(b[m:]))
    if is_zero_poly(b):
        return math.inf
    vals = []
    for val, x in ratio_extrema(a, b):
        bx = b[-1] if x == math.inf else peval(b, Q(x))
        if bx > 0:
            vals.append(val)
    return float(min(vals)) if vals else math.inf


def shift_is_nonnegative(a: QPoly, b: QPoly, t: float) -> bool:
    """Exact test of ``a(x) - t b(x) >= 0`` for all ``x >= 0`` (``t`` at its binary value)."""
    return nonnegative_on_halfline(_sub(a, [Q(t) * c for c in b]))[0]


def largest_confirmed(ok: Any, lo: float, hi: float) -> float:
    """Largest float in ``[lo, hi]`` for which ``ok`` holds, given ``ok(lo)`` and not ``ok(hi)``.

    Bisection to 1e-13 relative (1e-300 absolute near 0), so it always ends.
    """
    while hi - lo > max(1e-13 * hi, 1e-300):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:  # adjacent floats
            break
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def largest_nonnegative_shift(a: QPoly, b: QPoly) -> float:
    """Largest float alpha with ``a - alpha b >= 0`` on ``[0, inf)``, confirmed exactly.

    This is an add-on's marginal gain when ``a - alpha b`` is its positive-real
    test polynomial (:func:`sea_tune.analysis.alpha.alpha_max`).

    The stationary-point estimate is usually right to the last bits; it is
    accepted only if the exact test passes at it and fails just above it.
    Otherwise (ill-conditioned polynomials, or an estimate of 0) exact
    bisection decides. Past 1e6 the search stops at the largest value it
    confirmed.
    """

    def ok(alpha: float) -> bool:
        return shift_is_nonnegative(a, b, alpha)

    guess = _alpha_from_ab(a, b)
    if guess == math.inf and nonnegative_on_halfline([-c for c in b])[0]:
        return math.inf  # b <= 0 on the half-line (exact): alpha only adds passivity
    lo = 0.0
    if math.isfinite(guess) and guess > 0.0:
        for k in range(8):  # rounding can land just past the supremum
            trial = guess * (1.0 - (8.0**k) * 2.2e-16) if k else guess
            if ok(trial):
                lo = trial
                break
        above = lo * (1.0 + 1e-12)
        if lo > 0.0 and not ok(above):
            return largest_confirmed(ok, lo, above)
    hi = max(2.0 * lo, 1e-3)
    while ok(hi):  # find a failing upper bound
        lo, hi = hi, 2.0 * hi
        if hi > 1e6:
            return lo
    return largest_confirmed(ok, lo, hi)
