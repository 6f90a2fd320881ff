"""Ball-arithmetic power series of the sampled-data responses, for the rigorous certificates.

Every function of the sampled loop is evaluated at ``theta = c + t0 + t``
(``theta = w T``) as an arb power series in t (python-flint), ``t0`` being 0
or a ball ``[-r, r]``. :func:`series_expansion` turns such an evaluator into
the ``expand(c, a, b)`` that :func:`sea_tune.exact.interval.certify_nonnegative`
takes. The float counterpart of the hold, :func:`hold`, is here too, so that
both evaluations of the hold sit side by side.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..exact.interval import Expand, Expansion
from ..exact.poly import taylor_shift

__all__ = [
    "ArbPlant",
    "FractionSeries",
    "conj_series",
    "expm1_series",
    "hold",
    "hold_point_series",
    "make_expansion",
    "series_expansion",
    "z_poly_series",
    "z_series_at",
]

_SMALL_THETA = 1e-4  # below this w T the hold is evaluated from its Taylor series
#: steps of the hold's backward recurrence beyond the coefficients asked for, where |w T| <= 1: its start's
#: error 1/(K + 1) shrinks to at most n! / (K + 1)! (about 1e-30 for n = 12)
HOLD_RECURRENCE_EXTRA = 20


@dataclass(frozen=True)
class ArbPlant:
    """The plant's parameters in another number type (arb balls or exact rationals)."""

    inertia: Any
    damping: Any
    stiffness: Any


class FractionSeries(Protocol):
    """A loop whose numerators and denominators can be evaluated as series (:class:`~sea_tune.analysis.sampled.SampledLoop`)."""

    def fraction_series(self, c: float, t0: Any, n: int, which: Sequence[str] = ...) -> dict[str, tuple[Any, Any]]: ...


def hold(th: np.ndarray) -> np.ndarray:
    """``(1 - exp(-j theta))/(j theta)``, the zero-order hold at ``theta = w T`` (1 at DC)."""
    th = np.asarray(th, float)
    small = np.abs(th) < _SMALL_THETA
    safe = np.where(small, 1.0, th)
    exact = (1 - np.exp(-1j * safe)) / (1j * safe)
    series = 1 - 1j * th / 2 - th * th / 6 + 1j * th**3 / 24
    return np.where(small, series, exact)


def z_series_at(c: float, t0: Any, n: int) -> tuple[Any, Any, Any, Any, Any]:
    """At ``theta = c + t0 + t``: ``z_c - 1``, ``z_c = exp(jc)``, ``t0 + t``, ``z - z_c`` and theta, as arb series in t."""
    import flint

    acb = flint.acb
    zc1 = acb(0, c).expm1()
    zc = zc1 + 1
    dt = flint.acb_series([acb(t0), 1], prec=n)
    dz = zc * expm1_series(acb(0, 1) * dt, n)
    return zc1, zc, dt, dz, dt + c


def z_poly_series(p_delta: Sequence[Any], zc1: Any, dz: Any, n: int) -> Any:
    """A polynomial given in powers of ``z - 1`` (acb), at ``z = z_c + dz``: re-centred at ``z_c``, then Horner."""
    import flint

    p = taylor_shift(p_delta, zc1)
    acc = flint.acb_series([p[-1]], prec=n)
    for cc in p[-2::-1]:
        acc = acc * dz + cc
    return acc


def make_expansion(loops: Sequence[FractionSeries], keys: Sequence[Sequence[str]],
                   combine: Callable[[list[dict[str, tuple[Any, Any]]], Callable[[Any], Any]], Any], *,
                   order: int = 10) -> Expand:
    """``expand(c, a, b)`` for :func:`sea_tune.exact.interval.certify_nonnegative`, of a function of several loops.

    ``combine(fractions, conj)`` gets, for each loop, the dict of
    :meth:`SampledLoop.fraction_series <sea_tune.analysis.sampled.SampledLoop.fraction_series>`
    (the ``keys`` asked for that loop) and a conjugation for series in real t;
    it returns a series whose real part is the function to certify. The
    expansion's coefficients are at the point ``c``; its remainder bound is
    the next coefficient over ``[a, b]``.
    """

    def value(c: float, t0: Any, n: int) -> Any:
        return combine([lp.fraction_series(c, t0, n, k) for lp, k in zip(loops, keys)], conj_series)

    return series_expansion(value, order=order)


def conj_series(f: Any) -> Any:
    """The conjugate of an arb series in a real variable: conjugated coefficients."""
    import flint

    return flint.acb_series([x.conjugate() for x in f.coeffs()], prec=f.prec)


def series_expansion(value: Callable[[float, Any, int], Any], *, order: int = 10) -> Expand:
    """``expand(c, a, b)`` for :func:`sea_tune.exact.interval.certify_nonnegative` from a series evaluator.

    ``value(c, t0, n)`` returns ``F(c + t0 + t)`` as an arb series in t with
    ``n`` terms, ``t0`` being 0 or a ball ``[-r, r]``. The expansion's
    coefficients are those at the point ``c``; its remainder bound is the
    next coefficient over ``[a, b]``.
    """
    import flint

    acb = flint.acb

    def coeffs(f: Any, n: int) -> list[Any]:
        if f.prec < n:  # a series shorter than asked for would silently drop terms: refuse it
            raise ValueError(f"internal: power series truncated to {f.prec} < {n} terms")
        cs = list(f.coeffs())  # trailing coefficients that are exactly zero are not listed
        return cs + [acb(0)] * (n - len(cs))

    def tail(a: float, b: float) -> Any:
        """The next coefficient over [a, b], centred at its midpoint (a ball evaluation)."""
        m, r = 0.5 * (a + b), 0.5 * (b - a)
        with _series_cap(order + 2):
            nxt = coeffs(value(m, flint.arb(0, r), order + 2), order + 2)[order + 1]
        return abs(nxt) if nxt.is_finite() else None

    def expand(c: float, a: float, b: float) -> Expansion:
        with _series_cap(order + 2):
            cs = coeffs(value(c, flint.arb(0), order + 1), order + 1)
        # the remainder's bound only when a proof asks for it (lazily)
        return Expansion(cs, None, (lambda: tail(a, b)) if b > a else None)

    return expand


@contextmanager
def _series_cap(n: int) -> Iterator[None]:
    """python-flint truncates power series to ``ctx.cap`` terms (10 by default): raise it for the duration."""
    import flint

    old = flint.ctx.cap
    flint.ctx.cap = max(old, n)
    try:
        yield
    finally:
        flint.ctx.cap = old


def expm1_series(x: Any, n: int) -> Any:
    """Jets of ``exp(x) - 1``, the constant term from arb's expm1 (no cancellation near 0)."""
    import flint

    cs = list(x.exp().coeffs())
    cs += [flint.acb(0)] * (n - len(cs))
    xc = x.coeffs()  # empty for the zero series
    return flint.acb_series([(xc[0] if xc else flint.acb(0)).expm1(), *cs[1:n]], prec=n)


def hold_point_series(th: Any, n: int) -> Any:
    """Taylor coefficients of the hold ``(1 - exp(-j theta))/(j theta)`` for a series ``th = c + t``.

    Away from 0 (``|c| > 1``) by division. Near it, where the terms of the
    division (about ``1/c^k``) cancel in exact arithmetic but not in ball
    arithmetic, from ``hold(theta) = int_0^1 exp(-j theta s) ds``: the k-th
    coefficient is ``(-j)^k/k! I_k(c)`` with ``I_k = int_0^1 s^k exp(-j c s) ds``,
    by the backward recurrence ``I_{k-1} = (exp(-j c) + j c I_k)/k`` from
    ``|I_K| <= 1/(K + 1)`` (its error shrinks by ``|c|/k`` a step), so there
    is no removable singularity to divide through.
    """
    import flint

    acb = flint.acb
    I = acb(0, 1)
    cs = th.coeffs()
    c0 = cs[0] if cs else acb(0)
    if c0 == 0 and list(cs[1:2]) == [acb(1)]:  # at theta = 0 exactly the coefficients are (-j)^k / (k + 1)!
        return flint.acb_series([(-I) ** k / math.factorial(k + 1) for k in range(n)], prec=n)
    if c0.contains(0):
        return _hold_series_at_zero(th, c0, n)
    if float(abs(c0).upper()) > 1 or list(cs[1:2]) != [acb(1)] or any(x != 0 for x in cs[2:]) or not c0.imag == 0:
        return -expm1_series(-I * th, n) / (I * th)
    K = n + HOLD_RECURRENCE_EXTRA
    bound = flint.arb(0, 1.0 / K)  # |I_K| <= 1/(K + 1) for real c: a box holding that disc
    ik = acb(bound, bound)
    e, jc = (-I * c0).exp(), I * c0
    coeffs = [acb(0)] * n
    for k in range(K, 0, -1):
        ik = (e + jc * ik) / k  # I_{k-1}
        if k - 1 < n:
            coeffs[k - 1] = (-I) ** (k - 1) / math.factorial(k - 1) * ik
    return flint.acb_series(coeffs, prec=n)


def _hold_series_at_zero(th: Any, c0: Any, n: int) -> Any:
    """The hold's coefficients where the ball centre ``c0`` of ``th`` holds 0: its power series in ``th``, with a tail bound."""
    import flint

    acb = flint.acb
    I = acb(0, 1)
    # |c| <= rad <= 1: every Taylor coefficient of order k < n of the tail beyond degree M is at most
    # sum_{m > M} C(m, k) rad^(m - k) / (m + 1)! <= sum_{m > M} 2^m / (m + 1)!  (C(m, k) <= 2^m)
    rad = float(abs(c0).upper())
    if rad > 1:  # pragma: no cover - a ball holding 0 is near 0
        raise ValueError("hold series: ball too wide")
    M = 60
    acc = flint.acb_series([acb(1) / math.factorial(M + 1)], prec=n)
    for mm in range(M - 1, -1, -1):
        acc = acc * (-I * th) + acb(1) / math.factorial(mm + 1)
    tail = flint.arb(0, 2 * 2.0 ** (M + 1) / math.factorial(M + 2))
    return acc + flint.acb_series([acb(tail, tail)] * n, prec=n)
