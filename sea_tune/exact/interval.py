"""Rigorous sign decisions for ``Re F(x)`` on a real interval, ``F`` analytic (ball arithmetic).

Used where a condition is not a polynomial, such as ``Re Z(jw) >= 0`` for a
sampled-data loop, whose response mixes ``jw`` with ``exp(jwT)``. The caller
gives, at any real point ``c``:

* the Taylor coefficients ``F_k(c)``, ``k <= K``, as arb balls (python-flint),
  computed at the point itself, so they are tight;
* a bound ``B`` of ``|F^(K+1)|/(K+1)!`` over the interval (a ball evaluation
  of the series there; its overestimation is multiplied by ``r^(K+1)``).

By Taylor's theorem, on ``[c - r, c + r]``,
``Re F >= p(t) - B r^(K+1)`` with the polynomial ``p(t) = sum Re F_k t^k``
bounded below rigorously (its quadratic part exactly, the rest by absolute
values). Every bound is a proof.

:func:`certify_nonnegative` decides ``Re F(x) >= m`` on ``[lo, hi]``:

1. a float pre-screen on a dense grid finds a candidate minimum; a rigorous
   point value below ``m`` there is a *witness* that the condition fails;
2. branch and bound over a coarse partition: each interval is proved with the
   bound above, or bisected.

A point where ``Re F`` touches ``m`` exactly cannot be proved this way, except
at the left end ``lo`` when the caller gives the exact value there and ``F``
is real-even about it (``Re F_1(lo) = 0``), as ``Re Z`` is at ``w = 0``: the
expansion at ``lo`` itself has a remainder that vanishes like ``t^(K+1)``. A
search that exceeds its budget returns "undecided" (``ok = None``), never a
guess.

References
----------
.. [1] K. Makino, M. Berz, "Taylor models and other validated functional
   inclusion methods", Int. J. Pure Appl. Math. 4 (2003) 379-456.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

__all__ = ["Expansion", "IntervalVerdict", "arb_of", "certify_nonnegative"]


def arb_of(x: Any) -> Any:
    """A float, int or exact rational as an arb ball (exact rationals rounded outward)."""
    import flint

    if isinstance(x, float | int):
        return flint.arb(x)
    num, den = getattr(x, "numerator", None), getattr(x, "denominator", None)
    if num is not None:
        return flint.arb(flint.fmpq(int(num), int(den)))
    return flint.arb(x)


@dataclass(frozen=True)
class Expansion:
    """A Taylor expansion of ``F`` at a real point ``c``, with a bound of its remainder.

    Attributes
    ----------
    coeffs : list of acb
        ``F_k(c)``, ``k = 0..K``, computed at the point (tight).
    tail : arb or None
        ``B`` with ``|F(c + t) - sum_{k<=K} F_k t^k| <= B |t|^(K+1)`` for real
        ``t`` in the ball the expansion was asked for: ``B`` bounds
        ``|F^(K+1)|/(K+1)!`` over it (Taylor's theorem, integral form). None:
        it could not be bounded (a denominator ball reached 0).
    """

    coeffs: Sequence[Any]
    tail: Any
    #: computes ``tail`` on first use instead (see :attr:`bound`): a proof that fails on the polynomial part
    #: alone never needs it, and it is the costlier half of an expansion (a ball evaluation)
    lazy_tail: Callable[[], Any] | None = field(default=None, compare=False, repr=False)

    @cached_property
    def bound(self) -> Any:
        """``tail``, or what ``lazy_tail`` gives (None where it cannot be bounded: a ball division by 0)."""
        if self.lazy_tail is None:
            return self.tail
        try:
            return self.lazy_tail()
        except (ValueError, ZeroDivisionError):
            return None


#: ``expand(c, a, b)`` -> Expansion of F at the real point c, its remainder bounded for x in [a, b].
Expand = Callable[[float, float, float], Expansion]


@dataclass(frozen=True)
class IntervalVerdict:
    """Outcome of :func:`certify_nonnegative`.

    Attributes
    ----------
    ok : bool or None
        True: ``Re F >= m`` on the whole interval (proved). False: a witness
        point where ``Re F < m`` (proved). None: undecided within the budget.
    min_value : float
        The smallest value of ``Re F`` seen (float estimate at ``argmin``).
    argmin : float
        Where it was seen.
    witness : float or None
        A point where ``Re F < m`` is proved (``ok`` False).
    evaluations : int
        Expansions computed.
    """

    ok: bool | None
    min_value: float
    argmin: float
    witness: float | None
    evaluations: int


class VerdictCache:
    """Decided verdicts by a key that fixes the question (the function, the interval, the bound).

    Bounded (least recently used out first) and shared by the threads of a process. Only decided
    verdicts belong here: an undecided one may be decided with a larger budget.
    """

    def __init__(self, size: int = 512) -> None:
        self._d: OrderedDict[tuple[Any, ...], IntervalVerdict] = OrderedDict()
        self._size = size
        self._lock = threading.Lock()

    def get(self, key: tuple[Any, ...]) -> IntervalVerdict | None:
        with self._lock:
            if key in self._d:
                self._d.move_to_end(key)
                return self._d[key]
        return None

    def put(self, key: tuple[Any, ...], verdict: IntervalVerdict) -> None:
        with self._lock:
            self._d[key] = verdict
            while len(self._d) > self._size:
                self._d.popitem(last=False)


def certify_nonnegative(expand: Expand, values: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, *,
                        margin: float = 0.0, grid: int = 512, pieces: int = 8, value_at_lo: Any = None,
                        even_at_lo: bool = False, budget: int = 4000) -> IntervalVerdict:
    """Decide ``Re F(x) >= margin`` for every ``x`` in ``[lo, hi]``, rigorously.

    Parameters
    ----------
    expand : callable
        ``expand(c, a, b)`` returns an :class:`Expansion` of ``F`` at ``c``
        whose remainder is bounded for ``x`` in ``[a, b]``.
    values : callable
        Float evaluation of ``Re F`` on an array, for the pre-screen.
    lo, hi : float
        The interval, ``lo < hi``.
    margin : float
        The bound ``m``.
    grid : int
        Points of the float pre-screen grid.
    pieces : int
        Intervals of the first partition (refined where needed).
    value_at_lo : exact rational or arb, optional
        The exact value of ``Re F(lo)``; with ``even_at_lo`` the first
        interval is expanded at ``lo`` itself, which proves ``Re F >= m``
        even when ``Re F(lo) = m`` exactly.
    even_at_lo : bool
        ``Re F`` is even about ``lo`` (so its odd Taylor coefficients vanish there).
    budget : int
        At most this many expansions; beyond it the answer is undecided.
    """
    if not lo < hi:
        raise ValueError(f"certify_nonnegative: need lo < hi, got [{lo}, {hi}]")
    m = arb_of(margin)
    xs, vals = _prescreen(values, lo, hi, grid)
    finite = np.isfinite(vals)
    i_min = int(np.argmin(np.where(finite, vals, np.inf))) if finite.any() else 0
    search = _Search(expand, [float(vals[i_min]) if finite.any() else math.nan, float(xs[i_min])])
    if finite.any() and vals[i_min] < margin:  # 1. a witness, if the float screen sees one
        witness = _witness(search, values, xs, i_min, m)
        if witness is not None:
            return witness
    lo_exact = None if value_at_lo is None else arb_of(value_at_lo)
    even_lo = lo if even_at_lo and lo_exact is not None else None
    # 2. branch and bound, the intervals holding the smallest float values first
    return _branch_and_bound(search, _first_partition(lo, hi, pieces, xs, vals), m, even_lo, lo_exact, budget)


@dataclass
class _Search:
    """The state of one :func:`certify_nonnegative`: its expansions so far, and the smallest value seen ``[value, x]``."""

    expand: Expand
    best: list[float]
    evals: int = 0

    def expansion(self, c: float, a: float, b: float) -> Expansion | None:
        """:func:`_safe` ``expand(c, a, b)``, counted against the budget."""
        self.evals += 1
        return _safe(self.expand, c, a, b)

    def verdict(self, ok: bool | None) -> IntervalVerdict:
        """The verdict without a witness, reporting the smallest value seen."""
        return IntervalVerdict(ok, *self.best, None, self.evals)


def _prescreen(values: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, grid: int) -> tuple[np.ndarray, np.ndarray]:
    """The float pre-screen: ``Re F`` on a grid dense near ``lo`` and even across ``[lo, hi]``."""
    span = hi - lo
    xs = np.unique(np.concatenate([lo + span * np.logspace(-6, 0, grid // 2), np.linspace(lo, hi, grid // 2 + 1)]))
    with np.errstate(all="ignore"):
        vals = np.asarray(values(xs), float)
    return xs, vals


def _witness(search: _Search, values: Callable[[np.ndarray], np.ndarray], xs: np.ndarray, i_min: int,
             m: Any) -> IntervalVerdict | None:
    """A proved ``Re F < m`` at the float screen's minimum or at its golden-section refinement, or None."""
    for x in (float(xs[i_min]), _golden_min(values, xs, i_min)):
        e = search.expansion(x, x, x)
        gx = None if e is None else e.coeffs[0].real
        if gx is not None and gx < m:  # arb: True only if the whole ball is below m
            return IntervalVerdict(False, float(gx.mid()), x, x, search.evals)
    return None


def _first_partition(lo: float, hi: float, pieces: int, xs: np.ndarray, vals: np.ndarray) -> list[tuple[float, float]]:
    """The first intervals, ordered so that ``pop()`` takes the one holding the smallest float value first."""
    span = hi - lo
    edges = np.unique(np.concatenate([lo + span * np.logspace(-6, 0, pieces // 2 + 1), np.linspace(lo, hi, pieces // 2 + 1)]))
    stack = [(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]
    worst = [np.min(vals[(xs >= a) & (xs <= b)], initial=np.inf) for a, b in stack]
    return [stack[i] for i in np.argsort(worst)[::-1]]


def _branch_and_bound(search: _Search, stack: list[tuple[float, float]], m: Any, even_lo: float | None, lo_exact: Any,
                      budget: int) -> IntervalVerdict:
    """Prove each interval on ``stack`` or bisect it, until all are proved, a witness is found or the budget is spent.

    ``even_lo`` is the left end where ``Re F`` is even with the exact value
    ``lo_exact`` (None: no such end).
    """
    while stack:
        if search.evals >= budget:
            return search.verdict(None)
        a, b = stack.pop()
        if a == even_lo:
            e = search.expansion(a, a, b)
            if e is not None and _even_bound(e, lo_exact, b - a) >= m:
                continue
        else:
            proved = _prove_centred(search, a, b, m)
            if isinstance(proved, IntervalVerdict):
                return proved
            if proved:
                continue
        if b - a <= 4 * math.ulp(max(abs(a), abs(b), 1e-300)):
            return search.verdict(None)  # cannot split further
        mid = 0.5 * (a + b)
        stack.append((mid, b))
        stack.append((a, mid))
    return search.verdict(True)


def _prove_centred(search: _Search, a: float, b: float, m: Any) -> bool | IntervalVerdict:
    """``Re F >= m`` on ``[a, b]`` from the expansion at its midpoint: proved (True), not (False), or a witness there."""
    c, r = 0.5 * (a + b), 0.5 * (b - a)
    e = search.expansion(c, a, b)
    if e is None:
        return False
    g0 = e.coeffs[0].real
    if float(g0.mid()) < search.best[0] or not math.isfinite(search.best[0]):
        search.best = [float(g0.mid()), c]
    if g0 < m:
        return IntervalVerdict(False, float(g0.mid()), c, c, search.evals)
    part = _polynomial_bound(e, r)
    if not part >= m:
        # the crude bound of the polynomial's high terms fails more often than the polynomial does: bound it
        # on pieces of the interval (re-centred, no new expansion); the remainder only lowers the bound, so
        # it is computed only when the polynomial alone reaches m
        part = _split_polynomial_bound(e, r, m)
        if part is None:
            return False
    return bool(part - _remainder(e, r) >= m)


def _safe(expand: Expand, c: float, a: float, b: float) -> Expansion | None:
    """``expand(c, a, b)``, or None where ball arithmetic cannot bound it (a division by a ball holding 0)."""
    try:
        e = expand(c, a, b)
    except (ValueError, ZeroDivisionError):
        return None
    if not all(x.is_finite() for x in e.coeffs):
        return None
    return e


def _remainder(e: Expansion, t: float) -> Any:
    """The bound ``B |t|^(K+1)`` of the Taylor remainder, or infinity."""
    import flint

    tail = e.bound
    if tail is None or not tail.is_finite():
        return flint.arb("inf")
    return tail * flint.arb(t) ** len(e.coeffs)


def _polynomial_bound(e: Expansion, r: float) -> Any:
    """A rigorous lower bound of the Taylor polynomial ``sum Re F_k t^k`` for ``|t| <= r`` (no remainder)."""
    import flint

    return _poly_lower([x.real for x in e.coeffs], flint.arb(r))


#: levels a failed interval's Taylor polynomial is halved (re-centred on each piece, 2**depth pieces at most)
#: before the interval itself is bisected with new expansions, which cost about 30 times as much as a piece
POLY_SPLIT_DEPTH = 4


def _split_polynomial_bound(e: Expansion, r: float, m: Any) -> Any:
    """A rigorous lower bound (an exact arb point) of the Taylor polynomial of ``e`` on ``|t| <= r`` from its
    pieces, each bounded as :func:`_polynomial_bound` about its own centre; None if some piece cannot reach ``m``
    within :data:`POLY_SPLIT_DEPTH` halvings (or the polynomial is below ``m`` at a piece's centre)."""
    import flint

    poly = flint.arb_poly([x.real for x in e.coeffs])
    low = None
    stack = [(flint.arb(0), flint.arb(r), 0)]  # (centre, radius, depth): halving is exact in binary
    while stack:
        u, rho, depth = stack.pop()
        q = poly(flint.arb_poly([u, 1])).coeffs()  # p(u + v), a polynomial in v
        if not q:
            q = [flint.arb(0)]
        bound = _poly_lower(q, rho)
        if bound >= m:
            lb = bound.lower()
            low = lb if low is None or lb < low else low
        elif depth < POLY_SPLIT_DEPTH and not q[0] < m:
            h = rho / 2
            stack += [(u + h, h, depth + 1), (u - h, h, depth + 1)]
        else:
            return None
    return low


def _poly_lower(a: Sequence[Any], rr: Any) -> Any:
    """A rigorous lower bound of ``sum a_k t^k`` (real arb coefficients) for ``|t| <= rr``: the quadratic part
    exactly (:func:`_quad_min`), the rest by absolute values."""
    import flint

    tail = flint.arb(0)
    for k in range(3, len(a)):
        tail = tail + abs(a[k]) * rr**k
    quad = _quad_min(a[0], a[1] if len(a) > 1 else flint.arb(0), a[2] if len(a) > 2 else flint.arb(0), rr)
    return quad - tail


def _quad_min(a0: Any, a1: Any, a2: Any, r: Any) -> Any:
    """A rigorous lower bound of ``a0 + a1 t + a2 t^2`` over ``|t| <= r`` (balls for the coefficients)."""
    import flint

    lo2 = a2.lower()
    if lo2 > 0:  # convex: q(t) >= a0 + a1 t + lo2 t^2, minimised at t* = -a1 / (2 lo2) or at an end
        vertex = -a1 / (2 * lo2)
        if vertex > r:
            return a0 + a1 * r + lo2 * r * r
        if vertex < -r:
            return a0 - a1 * r + lo2 * r * r
        return a0 - a1 * a1 / (4 * lo2)
    # concave or undecided curvature: a2 t^2 >= lo2 t^2 >= lo2 r^2, and |a1 t| <= |a1| r
    return a0 - abs(a1) * r + (lo2 if lo2 < 0 else flint.arb(0)) * r * r


def _even_bound(e: Expansion, g0: Any, w: float) -> Any:
    """Lower bound of ``Re F(lo + t)``, ``0 <= t <= w``, from the expansion at ``lo`` of an even ``Re F``.

    ``Re F(lo + t) = g0 + t^2 (a_2 + sum_{k>2} a_k t^(k-2)) + R(t)`` with
    ``|R(t)| <= B t^(K+1)``; the bracket minus ``|R|/t^2`` is smallest at
    ``t = w``, so its value there, if not negative, proves ``>= g0``.
    """
    import flint

    a = [x.real for x in e.coeffs]
    ww = flint.arb(w)
    inner = a[2] if len(a) > 2 else flint.arb(0)
    for k in range(3, len(a)):
        if k % 2 == 1:
            continue  # odd coefficients vanish for an even function
        inner = inner - abs(a[k]) * ww ** (k - 2)
    inner = inner - _remainder(e, w) / (ww * ww)
    low = inner.lower()
    return g0 + (low if low < 0 else flint.arb(0)) * ww * ww


def _golden_min(values: Callable[[np.ndarray], np.ndarray], xs: np.ndarray, i: int) -> float:
    """Golden-section search for the float minimum around grid point i."""
    a, b = float(xs[max(i - 1, 0)]), float(xs[min(i + 1, xs.size - 1)])
    f = lambda x: float(values(np.array([x]))[0])  # noqa: E731
    gr = (math.sqrt(5) - 1) / 2
    c, d = b - gr * (b - a), a + gr * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(60):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - gr * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + gr * (b - a)
            fd = f(d)
    return c if fc < fd else d
