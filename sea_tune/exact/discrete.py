"""Exact discrete-time algebra: the binomial substitution behind Tustin and Cayley, and Schur stability.

Polynomials are ascending coefficient lists (see :mod:`sea_tune.exact.poly`),
in z or in the delta variable ``w = z - 1``. Everything but
:func:`schur_stable` is generic in the coefficient type (floats, exact
rationals, CasADi symbols): only ``+``, ``-`` and ``*`` are used.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .poly import Poly, padd, pmul, pscale, trim
from .rational import to_exact
from .sign import is_hurwitz, squarefree_part

__all__ = ["binomial_substitute", "cayley", "cayley_delta", "delta_power", "schur_stable"]


def binomial_substitute(p: Sequence[Any], top: Sequence[Any], bottom: Sequence[Any], n: int | None = None) -> Poly:
    """``sum_i p_i top^i bottom^(n - i)``: ``p(x)`` at ``x = top/bottom``, cleared by ``bottom^n``.

    Parameters
    ----------
    p : sequence
        Ascending coefficients of ``p(x)``, at most ``n + 1`` of them.
    top, bottom : sequence
        The two polynomials of the substitution (ascending), usually of degree 1.
    n : int, optional
        The power of ``bottom`` that clears the fractions; default ``deg p``.

    Returns
    -------
    list
        Ascending coefficients. The terms are summed in increasing ``i``, each
        ``p_i`` scaling the product ``top^i bottom^(n - i)`` (the order that
        :func:`cayley`, :func:`cayley_delta` and
        :func:`~sea_tune.model.implementation.tustin` rely on for their
        floating-point results).
    """
    n = len(p) - 1 if n is None else n
    pw_top, pw_bottom = [[1]], [[1]]
    for _ in range(n):
        pw_top.append(pmul(pw_top[-1], top))
        pw_bottom.append(pmul(pw_bottom[-1], bottom))
    out: Poly = [0] * (n + 1)
    for i, c in enumerate(p):
        out = padd(out, pscale(pmul(pw_top[i], pw_bottom[n - i]), c))
    return out


def delta_power(n: int) -> Poly:
    """``z^n = (1 + w)^n`` in powers of ``w = z - 1``."""
    out: Poly = [1]
    for _ in range(n):
        out = pmul(out, [1, 1])
    return out


def cayley(p: Sequence[Any]) -> Poly:
    """``(1 - w)^N p((1 + w)/(1 - w))``: Schur polynomials in z map to Hurwitz polynomials in w."""
    return binomial_substitute(p, [1, 1], [1, -1])


def cayley_delta(p: Sequence[Any]) -> Poly:
    """:func:`cayley` of a polynomial given in ``w = z - 1``: ``(1 - v)^N p(2v / (1 - v))``."""
    return binomial_substitute(p, [0, 2], [1, -1])


def schur_stable(p: Sequence[Any]) -> bool:
    """Exact test that every root of ``p`` (ascending, in z) lies strictly inside the unit circle."""
    q = trim(to_exact(p))
    if len(q) == 1:
        return q[0] != 0
    if sum(c * (-1) ** i for i, c in enumerate(q)) == 0:  # a root at z = -1: the Cayley map loses a degree
        return False
    return is_hurwitz(cayley(q))


#: spectral radii already found, by exact polynomial: a tuned loop's scenarios are asked again by its result
_RADII: dict[tuple[Any, ...], float] = {}
_RADII_SIZE = 256


def spectral_radius(p: Sequence[Any], dps: int = 40) -> float:
    """Largest root magnitude of an exact polynomial (ascending in z): a discrete loop's spectral radius.

    Repeated roots (a product law repeats its leaky integrator's ``z - a``) are what root finders separate
    worst, so the square-free part is taken first, exactly, and its simple roots by mpmath at ``dps`` digits.
    Remembered by polynomial (exact coefficients: the same polynomial, the same radius).
    """
    key = (dps, *p)
    if key not in _RADII:
        if len(_RADII) >= _RADII_SIZE:
            _RADII.pop(next(iter(_RADII)))
        _RADII[key] = _spectral_radius(p, dps)
    return _RADII[key]


def _spectral_radius(p: Sequence[Any], dps: int) -> float:
    import warnings

    import mpmath



    q = squarefree_part(trim(list(p)))
    if len(q) < 2:
        return 0.0
    with mpmath.workdps(dps), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # mpmath 1.4 prefers asc=True, which 1.3 lacks
        roots = mpmath.polyroots([mpmath.mpf(int(c.numerator)) / int(c.denominator) for c in reversed(q)],
                                 maxsteps=200, extraprec=2 * dps)
        return float(max(abs(x) for x in roots))
