"""A continuous port driven through a zero-order hold by a discrete controller that reads it, with no loop.

The haptic virtual wall is the example: its passivity is certified with the
ball-arithmetic certificate of the SEA loops (:mod:`sea_tune.analysis.series`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exact.interval import IntervalVerdict, arb_of, certify_nonnegative
from ..exact.poly import taylor_shift
from ..exact.rational import Q
from ..units import TWO_PI
from .series import conj_series, hold, hold_point_series, series_expansion, z_poly_series, z_series_at

__all__ = ["SampledPort"]


@dataclass(frozen=True)
class SampledPort:
    """A continuous port driven through a zero-order hold by a discrete controller that reads it; no loop.

    The port's velocity ``v`` is imposed. The controller samples
    ``y = G_y(s) v`` every ``T``, computes ``u_k = C(z) y_k``, and its output
    is held and applied ``delay_samples`` samples later; the port's force is
    ``F = G_0(s) v + G_u(s) u_held``. The measured signal does not depend on
    the controller's output (no loop through the plant), as for a haptic
    virtual wall (``G_0 = m s + b``, ``G_u = 1``, ``G_y = 1/s``,
    ``C = K + B (z - 1)/(T z)``).

    :meth:`passivity` decides ``Re Z >= margin`` on a band for the
    fundamental response ``Z = G_0 + G_u hold e^{-jwnT} C(e^{jwT}) G_y``
    with the ball-arithmetic certificate that proves the SEA loops
    (:func:`sea_tune.exact.interval.certify_nonnegative` on
    ``Re(N conj D)``, ``N`` and ``D`` entire). With no loop this fundamental is
    exact for sinusoidal velocities below the Nyquist frequency; it is not the
    passivity of the sampled-data port for every velocity, which also couples
    each frequency with its aliases (README, "The implementation model").

    Parameters
    ----------
    g0, gu, gy : (list, list)
        ``(num, den)`` in ascending powers of s.
    controller : (list, list)
        ``(num, den)`` of ``C`` in ascending powers of z.
    period_s : float
        Sample period T, s.
    delay_samples : int
        Whole samples of delay after the hold.
    """

    g0: tuple[Sequence[Any], Sequence[Any]]
    gu: tuple[Sequence[Any], Sequence[Any]]
    gy: tuple[Sequence[Any], Sequence[Any]]
    controller: tuple[Sequence[Any], Sequence[Any]]
    period_s: float
    delay_samples: int = 0

    @property
    def valid_below_hz(self) -> float:
        """The Nyquist frequency, Hz."""
        return 0.5 / self.period_s

    def _parts(self, ev_s: Any, ev_z: Any, hold: Any, delay: Any) -> tuple[Any, Any]:
        """``Z = N / D`` with ``D = d_0 d_u d_y d_C`` and N to match: no division, generic in the number type.

        ``ev_s(i, p)`` evaluates the i-th polynomial in s, ``ev_z(i, p)`` the i-th in z.
        """
        (n0, d0), (nu, du), (ny, dy) = ((ev_s(2 * i, g[0]), ev_s(2 * i + 1, g[1])) for i, g in enumerate((self.g0, self.gu, self.gy)))
        nc, dc = (ev_z(i, p) for i, p in enumerate(self.controller))
        return n0 * du * dy * dc + d0 * nu * ny * nc * hold * delay, d0 * du * dy * dc

    def fractions(self, w: Any) -> tuple[np.ndarray, np.ndarray]:
        """``N`` and ``D`` of the fundamental response ``Z = N / D`` at ``w`` rad/s (complex arrays)."""
        w = np.asarray(w, float)
        th = w * self.period_s
        zm1 = -2 * np.sin(th / 2) ** 2 + 1j * np.sin(th)  # exp(j theta) - 1 without cancellation
        ev = lambda p, x: np.polyval(np.asarray([float(c) for c in p][::-1]), x)  # noqa: E731
        z_delta = [[float(c) for c in taylor_shift([Q(x) for x in p])] for p in self.controller]
        return self._parts(lambda i, p: ev(p, 1j * w), lambda i, p: ev(z_delta[i], zm1), hold(th),
                           np.exp(-1j * th * self.delay_samples))

    def Z(self, w: Any) -> np.ndarray:
        """The fundamental response at ``w`` rad/s (complex array)."""
        num, den = self.fractions(w)
        return num / den

    def passivity(self, band_hz: tuple[float, float] | None = None, margin: float = 0.0, budget: int = 4000) -> IntervalVerdict:
        """Prove ``Re Z >= margin`` on ``band_hz`` (default ``[0, Nyquist]``), or a point where it fails.

        Every coefficient is taken as the exact rational of its value. The
        verdict's points are in ``theta = w T`` (``witness / (2 pi T)`` is in Hz).
        """
        import flint

        acb = flint.acb
        lo_hz, hi_hz = band_hz if band_hz is not None else (0.0, self.valid_below_hz)
        s_polys = [[acb(arb_of(Q(c))) for c in p] for g in (self.g0, self.gu, self.gy) for p in g]
        z_polys = [[acb(arb_of(c)) for c in taylor_shift([Q(x) for x in p])] for p in self.controller]
        inv_t, sh, n_del = arb_of(1 / Q(self.period_s)), arb_of(margin), self.delay_samples

        def value(c: float, t0: Any, n: int) -> Any:
            zc1, zc, dt, dz, th = z_series_at(c, t0, n)
            s = acb(0, 1) * th * inv_t

            def horner(i: int, _: Any) -> Any:
                p = s_polys[i]
                acc = flint.acb_series([p[-1]], prec=n)
                for cc in p[-2::-1]:
                    acc = acc * s + cc
                return acc

            delay = zc ** (-n_del) * (acb(0, -n_del) * dt).exp()
            num, den = self._parts(horner, lambda i, _: z_poly_series(z_polys[i], zc1, dz, n), hold_point_series(th, n), delay)
            return (num - sh * den) * conj_series(den)

        def values(th: np.ndarray) -> np.ndarray:
            num, den = self.fractions(th / self.period_s)
            return (num * np.conj(den)).real - margin * np.abs(den) ** 2

        scale = TWO_PI * self.period_s
        at_lo = None
        if lo_hz == 0.0:  # N, D real at DC (s = 0, z = 1, hold 1): Re(N conj D) - m |D|^2 = (N - m D) D
            n0, d0 = self._parts(lambda i, p: Q(p[0]), lambda i, p: sum((Q(x) for x in p), Q(0)), Q(1), Q(1))
            at_lo = (n0 - Q(margin) * d0) * d0
        return certify_nonnegative(series_expansion(value), values, lo_hz * scale, hi_hz * scale, value_at_lo=at_lo,
                                   even_at_lo=lo_hz == 0.0, budget=budget)
