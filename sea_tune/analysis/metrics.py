"""Scalar metrics of transfer functions: bandwidth, resonance peak, noise, mean impedance.

These take one transfer function; a loop's metrics are the :class:`~sea_tune.analysis.loops.Loop`
methods (``bandwidth_hz``, ``peak_db``, ``noise_rms``...), which pick the functions here that suit
its model. So this module imports no loop type.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from ..errors import ParameterError
from ..exact.poly import abs2
from ..exact.roots import normalised, positive_real_roots, ratio_extrema, x_scale_pow2
from ..units import TWO_PI
from .search import brentq, zoom_argmax, zoom_first


class RationalLike(Protocol):
    """What the exact metrics read of a :class:`sea_tune.analysis.loops.Rational` (which imports this module)."""

    num: tuple[float, ...]
    den: tuple[float, ...]

    def mag(self, w: Any) -> np.ndarray: ...

    @property
    def dc_gain(self) -> float: ...


def bandwidth(h: RationalLike) -> float:
    """First frequency (rad/s) where ``|H|`` falls below ``|H(0)|/sqrt(2)``.

    The crossings are the positive roots of ``|N|^2 - |H(0)|^2 |D|^2 / 2``,
    a polynomial in ``w^2``; the smallest one where ``|H|`` actually crosses
    downwards is polished with Brent's method. ``inf`` if it never falls.
    """
    h0 = abs(h.dc_gain)
    if not math.isfinite(h0) or h0 == 0.0:
        raise ParameterError("bandwidth needs a finite, non-zero DC gain")
    n2, d2 = abs2(list(h.num)), abs2(list(h.den))
    e = [(n2[i] if i < len(n2) else 0.0) - 0.5 * h0 * h0 * (d2[i] if i < len(d2) else 0.0) for i in range(max(len(n2), len(d2)))]
    ex = x_scale_pow2(d2)
    roots = positive_real_roots(normalised(e, ex)[0])
    x0 = 2.0**ex
    thr = h0 / math.sqrt(2.0)
    f = lambda w: float(h.mag(w)) - thr  # noqa: E731
    for xr in roots:
        w = math.sqrt(xr * x0)
        lo, hi = w * (1 - 1e-6), w * (1 + 1e-6)
        if f(lo) > 0 > f(hi):
            return brentq(f, lo, hi, xtol=1e-13 * w, rtol=1e-15)
    return math.inf


def peak_gain(h: RationalLike) -> tuple[float, float]:
    """Maximum of ``|H(jw)|`` over ``w >= 0`` and where it occurs (rad/s)."""
    val, x = max(ratio_extrema(abs2(list(h.num)), abs2(list(h.den))))
    return math.sqrt(max(val, 0.0)), math.sqrt(x)


def resonance_peak_db(h: RationalLike) -> float:
    """Resonance peak ``20 log10(max|H| / |H(0)|)`` in dB; 0 when ``|H|`` never exceeds ``|H(0)|``."""
    peak, _ = peak_gain(h)
    return 20.0 * math.log10(peak / abs(h.dc_gain))


def noise_asd(t: RationalLike, sigma: float, f_hz: Any) -> np.ndarray:
    """Noise amplitude spectral density ``|T(j 2 pi f)| sigma`` (the paper's N_n), at ``f_hz``."""
    return t.mag(TWO_PI * np.asarray(f_hz, float)) * sigma


def noise_rms(t: RationalLike, sigma: float, band_hz: tuple[float, float], *, rtol: float = 1e-9) -> float:
    """RMS output torque from white sensor noise of standard deviation ``sigma`` spread over ``band_hz``.

    The noise has the flat one-sided PSD ``sigma^2 / (f_hi - f_lo)``, so
    ``T = 1`` returns ``sigma``: ``rms^2 = mean over the band of |T|^2 sigma^2``,
    by :func:`rms_on_panels` split at the exact resonance (not scipy's quad,
    whose import was 0.3 s of every ideal-model command).
    """
    _, wpk = peak_gain(t)
    return rms_on_panels(t, sigma, band_hz, wpk, rtol)


@lru_cache(maxsize=8)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """numpy's ``leggauss(n)`` nodes and weights on [-1, 1], computed once per ``n`` (read-only: shared)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = w.flags.writeable = False
    return x, w


#: panels per decade of :func:`linear_band_nodes`, and its Gauss-Legendre nodes per panel
RMS_PANELS_PER_DECADE = 6
RMS_NODES_PER_PANEL = 8
#: decades of :func:`linear_band_nodes` below the top of the band on geometric panels (one panel below them)
RMS_DECADES = 5


def linear_band_nodes(band_hz: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (Hz) and weights of the mean over linear frequency on ``band_hz``: the noise RMS of a fixed quadrature.

    ``sum(w * |T|^2) sigma^2`` approximates :func:`noise_rms` squared (the
    tuner's posed ``noise_rms_max``). Composite Gauss-Legendre on geometric
    panels (:data:`RMS_PANELS_PER_DECADE` per decade over the top
    :data:`RMS_DECADES` decades, one panel below), so that a resonance
    anywhere in the band spans several nodes whatever the gains.
    """
    lo, hi = band_hz
    bottom = max(lo, hi * 10.0**-RMS_DECADES)
    n = max(1, math.ceil(math.log10(hi / bottom) * RMS_PANELS_PER_DECADE - 1e-9))
    e = np.geomspace(bottom, hi, n + 1)
    if lo < bottom:
        e = np.concatenate([[lo], e])
    x, w = gauss_legendre(RMS_NODES_PER_PANEL)
    a, b = e[:-1, None], e[1:, None]
    f = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()
    wt = (0.5 * (b - a) * w).ravel() / (hi - lo)
    return f, wt


#: Gauss-Legendre nodes per decade of the impedance band (16 per half decade)
IMPEDANCE_NODES_PER_DECADE = 32


#: points of the log grid the worst |Z| of ``tune.objective = "max_db"`` is taken on, beside the mean's nodes:
#: those alone are sparse, and a minimax optimum pushes its peak between them
MAX_GRID = 121


def max_band_nodes(mean_nodes_hz: np.ndarray, band_hz: tuple[float, float]) -> np.ndarray:
    """The nodes (Hz) of a worst value over ``band_hz``: the mean's nodes and :data:`MAX_GRID` log-spaced points
    from end to end."""
    lo, hi = band_hz
    return np.unique(np.concatenate([mean_nodes_hz, np.logspace(math.log10(lo), math.log10(hi), MAX_GRID)]))


def log_band_nodes(band_hz: tuple[float, float], per_decade: int = IMPEDANCE_NODES_PER_DECADE) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (Hz) and weights (summing to 1) of the mean over log-frequency on ``band_hz``.

    ``sum(w * g(f))`` is ``(1 / ln(hi/lo)) * int g(f) d(ln f)``, by 16-node
    Gauss-Legendre on equal panels in ``log10 f`` (``per_decade / 16`` of them
    per decade, at least one). The one definition of every "mean over the band"
    figure: the tuner's objective, ``impedance_db_mean`` and the fronts' ``impedance_db``.
    """
    lo, hi = (math.log10(b) for b in band_hz)
    panels = max(1, math.ceil((hi - lo) * per_decade / 16 - 1e-9))
    x, w = gauss_legendre(16)
    e = np.linspace(lo, hi, panels + 1)
    a, b = e[:-1, None], e[1:, None]
    u = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()
    wt = (0.5 * (b - a) * w).ravel() / (hi - lo)
    return 10.0**u, wt


def impedance_db_mean(z: Any, band_hz: tuple[float, float]) -> float:
    """Mean of ``20 log10 |Z|`` over log-frequency on ``band_hz``, dB re 1 N m s/rad (:func:`log_band_nodes`)."""
    f, wt = log_band_nodes(band_hz)
    return float(np.sum(wt * 20.0 * np.log10(z.mag(TWO_PI * f))))


def peak_from_damping(zeta: float) -> float:
    """Resonance peak (dB) of ``w^2/(s^2 + 2 zeta w s + w^2)``."""
    if zeta >= 1 / math.sqrt(2):
        return 0.0
    return -20 * math.log10(2 * zeta * math.sqrt(1 - zeta * zeta))


# ------------------------------------------- responses that are not rational in s
#
# The sampled loop's responses mix jw with exp(jwT): no polynomial to take roots
# of. These metrics search a dense grid and refine; they describe a design, while
# every requirement the tuner certifies is proved (sea_tune.exact.interval).


def _grid_hz(f_max_hz: float, n: int = 4000) -> np.ndarray:
    return np.logspace(-3, math.log10(f_max_hz), n)[:-1]


def bandwidth_numeric(h: Any, f_max_hz: float) -> float:
    """First frequency (rad/s) below ``f_max_hz`` where ``|H|`` falls below ``|H(0)|/sqrt 2``; inf if none.

    A dense log grid finds the first crossing, zoomed grids (:func:`~.search.zoom_first`) polish it to 1e-12 relative.
    """
    h0 = abs(h.dc_gain)
    if not math.isfinite(h0) or h0 == 0.0:
        raise ParameterError("bandwidth needs a finite, non-zero DC gain")
    thr = h0 / math.sqrt(2.0)
    f = _grid_hz(f_max_hz)
    below = np.nonzero(h.mag(TWO_PI * f) < thr)[0]
    if below.size == 0:
        return math.inf
    i = int(below[0])
    a, b = zoom_first(lambda x: h.mag(TWO_PI * x) < thr, (f[i - 1] if i > 0 else 0.0), f[i])
    return TWO_PI * 0.5 * (a + b)


def peak_numeric(h: Any, f_max_hz: float) -> tuple[float, float]:
    """Maximum of ``|H(jw)|`` on ``[0, f_max_hz)`` and where (rad/s): dense grid, then zoomed grids (:func:`~.search.zoom_argmax`)."""
    f = np.concatenate([[0.0], _grid_hz(f_max_hz)])
    mags = h.mag(TWO_PI * f)
    i = int(np.argmax(mags))
    if i == 0:
        return float(mags[0]), 0.0
    x, v = zoom_argmax(lambda fx: h.mag(TWO_PI * fx), f[i - 1], f[min(i + 1, f.size - 1)])
    best = max((v, x), (float(mags[i]), f[i]))
    return best[0], TWO_PI * best[1]


def resonance_peak_db_numeric(h: Any, f_max_hz: float) -> float:
    """``20 log10(max|H| / |H(0)|)`` on ``[0, f_max_hz)``, dB."""
    return 20.0 * math.log10(peak_numeric(h, f_max_hz)[0] / abs(h.dc_gain))


def noise_rms_numeric(t: Any, sigma: float, band_hz: tuple[float, float], *, rtol: float = 1e-9) -> float:
    """RMS output torque from white noise spread flat over ``band_hz`` (the Nyquist band of sampled noise).

    ``rms^2 = (sigma^2 / (f_hi - f_lo)) int |T|^2 df``, by composite Gauss-Legendre on panels at
    decades and at the peak of ``|T|``, doubled until two estimates agree to ``rtol``.
    """
    _, wpk = peak_numeric(t, band_hz[1])
    return rms_on_panels(t, sigma, band_hz, wpk, rtol)


def rms_on_panels(t: Any, sigma: float, band_hz: tuple[float, float], w_peak: float, rtol: float = 1e-9) -> float:
    """``sigma sqrt(mean over band_hz of |T|^2)``: composite 16-point Gauss-Legendre on panels split at the decades
    and at the peak of ``|T|`` (``w_peak``, rad/s), each halved until two estimates agree to ``rtol``."""
    lo, hi = band_hz
    wpk = w_peak
    pts = sorted({p for p in [wpk / TWO_PI] + [10.0**k for k in range(-3, 6)] if lo < p < hi})
    edges = np.array([lo, *pts, hi])
    x16, w16 = gauss_legendre(16)
    prev = math.nan
    for level in range(12):
        sub = 2**level
        e = np.concatenate([np.linspace(a, b, sub + 1)[:-1] for a, b in zip(edges[:-1], edges[1:])] + [[hi]])
        a, b = e[:-1, None], e[1:, None]
        f = 0.5 * (b - a) * x16 + 0.5 * (a + b)
        total = float(np.sum(0.5 * (b - a) * w16 * t.mag(TWO_PI * f) ** 2))
        if abs(total - prev) <= rtol * abs(total):
            break
        prev = total
    return sigma * math.sqrt(total / (hi - lo))


def total_noise_rms(rms: Mapping[str, float]) -> float:
    """The total RMS noise torque (N m) of independent sensor noises: the root sum of squares of each one's RMS."""
    return math.sqrt(sum(x * x for x in rms.values()))

