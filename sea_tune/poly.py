"""Polynomial arithmetic on coefficient lists, shared by numeric and symbolic code.

Polynomials are Python lists of coefficients in *ascending* powers,
``[c0, c1, c2]`` for ``c0 + c1*s + c2*s**2``. The elements may be floats,
numpy scalars or CasADi symbols: only ``+``, ``-`` and ``*`` are used, so the
same control-law code builds numeric closed loops and CasADi expressions.

Evaluation on the imaginary axis is split into real and imaginary parts once,
in :func:`jw_split`, because CasADi has no complex numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

Poly = list[Any]


def padd(a: Sequence[Any], b: Sequence[Any]) -> Poly:
    """Sum of two polynomials."""
    n = max(len(a), len(b))
    return [(a[i] if i < len(a) else 0) + (b[i] if i < len(b) else 0) for i in range(n)]


def psub(a: Sequence[Any], b: Sequence[Any]) -> Poly:
    """Difference ``a - b`` of two polynomials."""
    return padd(a, pscale(b, -1))


def pscale(a: Sequence[Any], c: Any) -> Poly:
    """Polynomial ``a`` times the scalar ``c``."""
    return [c * x for x in a]


def pmul(a: Sequence[Any], b: Sequence[Any]) -> Poly:
    """Product of two polynomials."""
    if not a or not b:
        return [0]
    out: Poly = [0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return out


def pshift(a: Sequence[Any], n: int = 1) -> Poly:
    """Polynomial ``a`` times ``s**n``."""
    return [0] * n + list(a)


def jw_split(c: Sequence[Any]) -> tuple[Poly, Poly]:
    """Split ``p(jw)`` into even and odd parts as polynomials in ``x = w**2``.

    Returns ``(A, B)`` with ``p(jw) = A(w**2) + j*w*B(w**2)``.

    Parameters
    ----------
    c : sequence
        Coefficients of ``p(s)`` in ascending powers of ``s``.
    """
    a: Poly = []
    b: Poly = []
    for k, ck in enumerate(c):
        sign = -1 if (k // 2) % 2 else 1
        (a if k % 2 == 0 else b).append(sign * ck)
    return a or [0], b or [0]


def peval(c: Sequence[Any], x: Any) -> Any:
    """Evaluate a polynomial at ``x`` by Horner's rule (works on arrays and symbols)."""
    acc: Any = 0
    for ck in reversed(c):
        acc = acc * x + ck
    return acc


def eval_jw(c: Sequence[Any], w: Any) -> tuple[Any, Any]:
    """Real and imaginary parts of ``p(jw)``; ``w`` in rad/s, array or symbol."""
    a, b = jw_split(c)
    x = w * w
    return peval(a, x), w * peval(b, x)


def re_product_conj(n: Sequence[Any], d: Sequence[Any]) -> Poly:
    """``Re[n(jw) d(-jw)]`` as a polynomial in ``x = w**2``.

    For ``Z = n/d`` this has the sign of ``Re Z(jw)``; it is the positive-real
    test polynomial.
    """
    an, bn = jw_split(n)
    ad, bd = jw_split(d)
    return padd(pmul(an, ad), pshift(pmul(bn, bd)))


def abs2(c: Sequence[Any]) -> Poly:
    """``|p(jw)|**2`` as a polynomial in ``x = w**2``."""
    return re_product_conj(c, c)


def pderiv(a: Sequence[Any]) -> Poly:
    """Derivative of a polynomial."""
    return [i * a[i] for i in range(1, len(a))] or [0]


def _trimmed_floats(a: Sequence[Any]) -> list[float]:
    out = [float(c) for c in a]
    while len(out) > 1 and out[-1] == 0.0:
        out.pop()
    return out


def x_scale(p: Sequence[float]) -> float:
    """Geometric mean of the root magnitudes of ``p``: the natural unit of its variable."""
    nz = [i for i, c in enumerate(p) if c != 0]
    if len(nz) < 2:
        return 1.0
    lo, hi = nz[0], nz[-1]
    return float(abs(p[lo] / p[hi]) ** (1.0 / (hi - lo)))


def positive_real_roots(p: Sequence[float]) -> list[float]:
    """Positive real roots of a float polynomial (ascending), sorted."""
    import numpy as np

    q = _trimmed_floats(p)
    if len(q) < 2:
        return []
    rts = np.roots(q[::-1])
    keep = (np.abs(rts.imag) <= 1e-7 * np.maximum(1.0, np.abs(rts))) & (rts.real > 0)
    return sorted(float(x) for x in rts[keep].real)


def ratio_extrema(n: Sequence[Any], d: Sequence[Any]) -> list[tuple[float, float]]:
    """Candidate extrema of ``n(x)/d(x)`` on ``[0, inf]`` as ``(value, x)`` pairs.

    The candidates are ``x = 0`` (if ``d(0) != 0``), every stationary point in
    ``(0, inf)`` and the limit ``x -> inf`` (``x = inf``). The variable is
    rescaled by the root scale of ``d`` before root finding, so that the
    stationarity polynomial is well conditioned.
    """
    nf, df = _trimmed_floats(n), _trimmed_floats(d)
    x0 = x_scale(df)
    ns = [c * x0**i for i, c in enumerate(nf)]
    ds = [c * x0**i for i, c in enumerate(df)]
    out: list[tuple[float, float]] = []
    if ds[0] != 0.0:
        out.append((ns[0] / ds[0], 0.0))
    if len(ns) == len(ds):
        lim = ns[-1] / ds[-1]
    elif len(ns) < len(ds):
        lim = 0.0
    else:
        lim = float("inf") if ns[-1] > 0 else float("-inf")
    out.append((lim, float("inf")))
    w = psub(pmul(pderiv(ns), ds), pmul(ns, pderiv(ds)))
    for xs in positive_real_roots(w):
        out.append((peval(ns, xs) / peval(ds, xs), xs * x0))
    return out
