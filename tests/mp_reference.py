"""An independent 50-digit reference for the passivity certificate, built on mpmath alone.

Nothing here imports sea_tune. For ``Z = N/D`` with rational coefficients
(ascending powers of s) it decides

* stability: every root of ``D`` (as given, no cancellation) has a negative
  real part, from ``mpmath.polyroots`` at 50 digits;
* the behaviour at infinity, from the degrees and leading coefficients: at
  most a simple pole, with a positive residue ``lim Z(s)/s``;
* ``Re Z(jw) >= 0``: ``r(x) = Re[N(jw) conj D(jw)]`` (``x = w^2``) is built
  from complex products written out here, its real roots are found with
  ``polyroots`` and its sign is read between and beyond them;
* touching: ``Re Z`` reaches zero at some ``0 < w < inf`` where ``Z`` is
  finite (a real root of ``r`` of higher multiplicity than in ``|D(jw)|^2``).

Multiple roots are split off exactly (in Fractions) before the root finder
runs, so it only sees simple roots, and their multiplicities are known.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import mpmath as mp
import numpy as np
from mpmath.libmp import NoConvergence

DPS = 50
#: relative size below which a real or imaginary part (or a polynomial value) counts as zero
TIE = mp.mpf("1e-30")


@dataclass(frozen=True)
class Verdict:
    stable: bool
    at_infinity_ok: bool
    nonnegative_real_part: bool
    touches_zero: bool

    @property
    def passive(self) -> bool:
        return self.stable and self.at_infinity_ok and self.nonnegative_real_part


def _trim(c: list[Fraction]) -> list[Fraction]:
    c = [Fraction(x) for x in c]
    while len(c) > 1 and c[-1] == 0:
        c.pop()
    return c


def _mpf(q: Fraction) -> mp.mpf:
    return mp.mpf(q.numerator) / q.denominator


def _deriv(a: list[Fraction]) -> list[Fraction]:
    return [i * a[i] for i in range(1, len(a))] or [Fraction(0)]


def _divmod(a: list[Fraction], b: list[Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    a, q = list(a), [Fraction(0)] * max(1, len(a) - len(b) + 1)
    for i in range(len(a) - len(b), -1, -1):
        q[i] = a[i + len(b) - 1] / b[-1]
        for j, bj in enumerate(b):
            a[i + j] -= q[i] * bj
    return _trim(q), _trim(a[: len(b) - 1] or [Fraction(0)])


def _gcd(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    while not (len(b) == 1 and b[0] == 0):
        a, b = b, _divmod(a, b)[1]
    return [c / a[-1] for c in a]


def _roots(c: list[Fraction]) -> list[tuple[mp.mpc, int]]:
    """The distinct complex roots of a real polynomial (ascending, degree >= 1) to 50 digits, with multiplicities.

    Multiple roots are split off exactly first (``p / gcd(p, p')`` has the same
    roots, all simple), so that Durand-Kerner converges fast; numpy's float
    roots only seed it. A root's multiplicity is one more than the number of
    the repeated gcds ``g_{k+1} = gcd(g_k, g_k')`` that vanish there.
    """
    chain = [c]
    while len(chain[-1]) > 1:
        chain.append(_gcd(chain[-1], _deriv(chain[-1])))
    simple = _divmod(c, chain[1])[0] if len(chain) > 1 else c
    init = [complex(z) for z in np.roots([float(x) for x in reversed(simple)])]
    coeffs = [_mpf(x) for x in simple]
    roots = None
    for extra in (60, 300, 1200):
        try:
            roots = mp.polyroots(coeffs, maxsteps=200, extraprec=extra, roots_init=init, asc=True)
            break
        except NoConvergence:
            continue
    if roots is None:
        raise RuntimeError(f"reference: polyroots did not converge for {c}")

    def vanishes(g: list[Fraction], z: mp.mpc) -> bool:
        val = mp.polyval([_mpf(x) for x in g], z, asc=True)
        return abs(val) <= TIE * sum(abs(_mpf(x)) * abs(z) ** i for i, x in enumerate(g))

    return [(z, 1 + sum(1 for g in chain[1:] if len(g) > 1 and vanishes(g, z))) for z in roots]


def re_product_conj(n: list[Fraction], d: list[Fraction]) -> list[Fraction]:
    """``Re[N(jw) conj D(jw)]`` as exact coefficients in ``x = w^2``.

    ``N(jw) conj D(jw) = sum n_a d_b j^a (-j)^b w^(a+b)`` and
    ``j^a (-j)^b = (-1)^b j^(a+b)``, real only for even ``a + b``.
    """
    out = [Fraction(0)] * ((len(n) + len(d)) // 2 + 1)
    for a, na in enumerate(n):
        for b, db in enumerate(d):
            if (a + b) % 2 == 0:
                out[(a + b) // 2] += na * db * (-1) ** b * (-1) ** ((a + b) // 2)
    return _trim(out)


def _check_r(n: list[Fraction], d: list[Fraction], r: list[Fraction]) -> None:
    """Self-check of the expansion at one frequency, with complex arithmetic."""
    w = mp.mpf(3) / 7
    s = mp.mpc(0, w)
    val = mp.re(mp.polyval([_mpf(x) for x in n], s, asc=True) * mp.conj(mp.polyval([_mpf(x) for x in d], s, asc=True)))
    ref = mp.polyval([_mpf(x) for x in r], w * w, asc=True)
    assert abs(val - ref) <= mp.mpf("1e-40") * (1 + abs(val)), "reference: r(x) expansion is wrong"


def reference(num: list, den: list) -> Verdict:
    """The 50-digit verdict for ``Z = num/den`` (ascending coefficients, ints or Fractions)."""
    with mp.workdps(DPS):
        n, d = _trim(num), _trim(den)
        if len(d) == 1 and d[0] == 0:
            raise ValueError("zero denominator")
        # stability, from the roots of the denominator as given
        droots = _roots(d) if len(d) > 1 else []
        stable = all(mp.re(z) < -TIE * max(1, abs(z)) for z, _ in droots)
        # at infinity: Z ~ (n_lead / d_lead) s^k
        zero_num = len(n) == 1 and n[0] == 0
        k = (len(n) - 1) - (len(d) - 1)
        at_inf = zero_num or k <= 0 or (k == 1 and n[-1] / d[-1] > 0)
        # the real part on the axis
        r = re_product_conj(n, d)
        _check_r(n, d, r)
        if len(r) == 1:
            return Verdict(stable, at_inf, r[0] >= 0, r[0] == 0)
        positive = sorted(
            (mp.re(z), m) for z, m in _roots(r) if abs(mp.im(z)) <= TIE * max(1, abs(z)) and mp.re(z) > TIE
        )
        rc = [_mpf(x) for x in r]
        edges = [mp.mpf(0)] + [x for x, _ in positive]
        probes = [(a + b) / 2 for a, b in zip(edges, edges[1:])] + [2 * edges[-1] + 1]
        nonneg = True
        for x in probes:
            val = mp.polyval(rc, x, asc=True)
            size = sum(abs(c) * x**i for i, c in enumerate(rc))
            if val < -mp.mpf("1e-40") * size:
                nonneg = False
        # a root of r is a touch unless a pole on the axis accounts for it: a root jw0 of D of
        # multiplicity m puts (x - w0^2)^(2m) into |D(jw)|^2 and so into r as well
        axis = [(mp.im(z) ** 2, m) for z, m in droots if abs(mp.re(z)) <= TIE * max(1, abs(z)) and mp.im(z) > 0]
        touches = False
        for x, m in positive:
            m_pole = sum(2 * k for xp, k in axis if abs(xp - x) <= TIE * max(1, x))
            touches = touches or m > m_pole
        return Verdict(stable, at_inf, nonneg, nonneg and touches)
