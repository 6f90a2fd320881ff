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
from .margin import agreeing_margin, candidates, float_positive_roots, lowest_candidate, qfloat
from .poly import abs2, is_zero_poly, jw_split, pdivmod, peval, pgcd, re_product_conj, trim
from .rational import Q, QPoly, to_exact
from .roots import ratio_extrema
from .sign import decide_nonnegative, exact_polynomial, nonnegative_on_halfline, routh_hurwitz, sturm, trimmed_sub

__all__ = ["PassivityCertificate", "certify", "largest_confirmed", "largest_nonnegative_shift", "shift_is_nonnegative"]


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
    nq = exact_polynomial(num, "certify: numerator")
    dq = exact_polynomial(den, "certify: denominator")
    if is_zero_poly(dq):
        raise ParameterError("certify: denominator is the zero polynomial (every coefficient is 0); Z = num/den is undefined")
    stable = routh_hurwitz(dq)
    at_infinity = _pole_at_infinity(nq, dq)
    r = to_exact(re_product_conj(nq, dq))
    nonneg, touches, min_re, w_min = _real_part(r, dq, stable, margin)
    hz = w_min / TWO_PI
    return PassivityCertificate(
        passive=stable and at_infinity is None and nonneg,
        stable=stable,
        nonnegative_real_part=nonneg,
        touches_zero=touches,
        min_re_z=float(min_re),
        min_re_z_hz=float(hz),
        reason=_reason(nq, dq, r, stable, at_infinity, nonneg, touches, min_re, hz, margin),
    )


def _real_part(r: QPoly, dq: QPoly, stable: bool, margin: bool) -> tuple[bool, bool, float, float]:
    """The exact verdict on ``r = Re[N(jw) D(-jw)] >= 0`` and the margin that agrees with it.

    Returns ``(nonnegative, touches, min_re_z, w_min)``, ``w_min`` in rad/s
    (NaN for both margin fields with ``margin=False``).
    """
    # poles on the imaginary axis are roots of r and |D|^2 alike: cancel them where Re Z is measured
    r_z, d2_z = _cancel_axis_poles(r, dq) if margin and not stable else (r, None)
    cands = candidates(r_z, dq, d2_z) if margin else []
    lowest = lowest_candidate(cands) if margin else (math.nan, math.nan)
    nonneg, touches = decide_nonnegative(r, Q(0), None, (lowest[1],))
    if touches and not stable:  # r's root may be a pole on the axis: does Re Z itself reach 0?
        if not margin:
            r_z, d2_z = _cancel_axis_poles(r, dq)
        if r_z is not r:
            touches = decide_nonnegative(r_z, Q(0), None, ())[1]
    if margin:
        min_re, w_min = agreeing_margin(lowest, cands, nonneg, touches, r_z, d2_z, r, dq)
    else:
        min_re, w_min = math.nan, math.nan
    return nonneg, touches, min_re, w_min


def _reason(nq: QPoly, dq: QPoly, r: QPoly, stable: bool, at_infinity: str | None, nonneg: bool, touches: bool,
            min_re: float, hz: float, margin: bool) -> str:
    """One sentence for the verdict of :func:`certify`: the condition that failed, or why it is passive."""
    if not stable:
        return f"not passive: {_instability(dq)}"
    if at_infinity:
        return f"not passive: {at_infinity}"
    if not nonneg:
        return f"not passive: Re Z < 0, min {min_re:.4g} N m s/rad at {hz:.4g} Hz" if margin else "not passive: Re Z < 0 somewhere"
    if is_zero_poly(r):
        return "marginally passive: lossless, Re Z(jw) = 0 for all w"
    if touches:
        return f"marginally passive: Re Z touches 0 at {hz:.4g} Hz" if margin else "marginally passive: Re Z touches 0"
    if len(nq) > len(dq):
        return f"passive: stable, Re Z(jw) >= 0 for all w, and Z ~ {qfloat(nq[-1] / dq[-1]):.4g} s at infinity"
    return "passive: stable and Re Z(jw) >= 0 for all w"


def _pole_at_infinity(nq: QPoly, dq: QPoly) -> str | None:
    """Why ``Z = nq/dq`` cannot be positive real at ``s -> inf``, or None if it can."""
    k = len(nq) - len(dq)  # Z ~ c s^k
    if k <= 0 or is_zero_poly(nq):
        return None
    if k >= 2:
        return f"Z grows like s^{k} at infinity; a positive-real Z has at most a simple pole there (Z ~ c s, c > 0)"
    c = nq[-1] / dq[-1]
    if c < 0:
        return f"Z ~ {qfloat(c):.4g} s at infinity, a pole with a negative residue; a positive-real Z ~ c s needs c > 0"
    return None


def _instability(dq: QPoly) -> str:
    """Words for a denominator that is not Hurwitz: a root on the imaginary axis, or the closed loop is unstable."""
    if dq[0] == 0:
        return "a pole at s = 0 on the imaginary axis; passive here requires every finite pole in the open left half-plane"
    a, b = (to_exact(p) for p in jw_split(dq))
    g = pgcd(a, b)  # D(jw) = A(w^2) + j w B(w^2) = 0 with w > 0 needs a common positive root of A and B
    if len(g) > 1 and sturm(g, Q(0), None)[0] > 0:
        xs = float_positive_roots(g)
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
    return nonnegative_on_halfline(trimmed_sub(a, [Q(t) * c for c in b]))[0]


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
