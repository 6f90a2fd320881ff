"""The sampled loop's -3 dB bandwidth, proved: no crossing below it, and |H| below the threshold just above it.

The float figure (a dense log grid, then zoomed grids) can step over a narrow dip of ``|H|`` below
``|H(0)|/sqrt(2)`` and report a later crossing. Here the figure is checked the way passivity is:
``F = |N|^2 - |H(0)|^2 |D|^2 / 2`` (with ``H = N/D`` from
:func:`~sea_tune.analysis.fractions.loop_fractions`, both entire in ``theta = w T``) is proved
positive on ``[0, f (1 - rtol)]`` with ball arithmetic
(:func:`~sea_tune.exact.interval.certify_nonnegative`), and negative at ``f (1 + rtol)``. Where the
proof finds a dip first, the first crossing is looked for again below it, on a finer grid, and proved
again.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..exact.interval import arb_of, certify_nonnegative
from ..units import TWO_PI
from .metrics import bandwidth_numeric
from .search import zoom_first

__all__ = ["BANDWIDTH_RTOL", "proved_bandwidth_hz"]

#: the proved figure's relative accuracy: no crossing below ``f (1 - rtol)``, and one below ``f (1 + rtol)``
BANDWIDTH_RTOL = 1e-6
#: how often a dip the proof found sends the search below it before the figure is given as sampled
ROUNDS = 4


def proved_bandwidth_hz(loop: Any, budget: int = 4000) -> tuple[float, bool]:
    """``(bandwidth in Hz, proved)`` of a stable sampled loop's H below its Nyquist frequency.

    ``proved`` is False when a proof did not close within ``budget`` expansions (then the figure is
    the float search's, as sampled); ``inf`` is proved when ``|H|`` stays above the threshold up to
    ``(1 - rtol)`` times the Nyquist frequency.
    """
    n0, d0 = loop._exact_fractions_at_dc("H")
    thr2 = (n0 / d0) ** 2 / 2  # exact: |H(0)|^2 / 2
    scale = TWO_PI * loop.period_s
    expand = _expansion(loop, arb_of(thr2))
    thr2_f = float(thr2)

    def values(th: np.ndarray) -> np.ndarray:
        num, den = loop.fractions(th / loop.period_s, ("H",))["H"]
        return np.abs(num) ** 2 - thr2_f * np.abs(den) ** 2

    f_max = loop.valid_below_hz
    bw = bandwidth_numeric(loop.H, f_max) / TWO_PI
    for _ in range(ROUNDS):
        top = f_max if math.isinf(bw) else bw
        verdict = certify_nonnegative(expand, values, 0.0, top * (1 - BANDWIDTH_RTOL) * scale,
                                      value_at_lo=n0 * n0 - thr2 * d0 * d0, even_at_lo=True, budget=budget)
        if verdict.ok is None:
            return bw, False
        if verdict.ok:
            return bw, math.isinf(bw) or _below_at(expand, bw * (1 + BANDWIDTH_RTOL) * scale)
        bw = _first_crossing_below(loop, thr2_f, verdict.witness / scale)
    return bw, False


def _expansion(loop: Any, thr2: Any) -> Any:
    from .series import make_expansion

    def combine(frs: Any, conj: Any) -> Any:
        num, den = frs[0]["H"]
        return num * conj(num) - thr2 * den * conj(den)

    return make_expansion([loop], [("H",)], combine)


def _below_at(expand: Any, theta: float) -> bool:
    """``F(theta) < 0``, proved (the ball of its value lies below zero)."""
    value = expand(theta, theta, theta).coeffs[0].real
    return bool(value < 0)


def _first_crossing_below(loop: Any, thr2: float, f_hz: float) -> float:
    """The first frequency below ``f_hz`` (where ``|H|`` is proved below the threshold) at which it falls below, Hz."""
    thr = math.sqrt(thr2)
    f = np.linspace(0.0, f_hz, 20001)[1:]
    below = np.nonzero(loop.H.mag(TWO_PI * f) < thr)[0]
    i = int(below[0]) if below.size else f.size - 1
    a, b = zoom_first(lambda x: loop.H.mag(TWO_PI * x) < thr, f[i - 1] if i > 0 else 0.0, f[i])
    return 0.5 * (a + b)
