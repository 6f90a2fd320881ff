"""The certificate of what is flashed: the exported coefficients, rounded as the header runs them, proved again.

The analysis certifies the controller's exact law. The firmware runs
something else: each path's gain and biquad coefficients as literals in the
header's precision (``double``, or ``float`` for the CMSIS variant). Near
``z = 1`` a cascade's response is sensitive to its coefficients (a pole at
distance d from 1 moves by about eps / d), so a design certified at the edge
can lose stability or passivity in float32.

:func:`certify_program` builds the discrete law *from the rounded
coefficients themselves*, as exact rationals of the binary values the C
compiler stores: each path ``gain * prod (b0 z^2 + b1 z + b2) / (z^2 + a1 z +
a2)``, MRAC's adaptive terms added at their start values, over the product of
every path's denominator (each path runs its own sections, so every section's
poles are modes of the flashed controller, not only the least common
multiple the analysis uses). That law goes through the analysis's own proofs:
exact Schur stability of the sampled loop and the ball-arithmetic proof of
``Re Z >= 0`` on the certified band (:class:`~sea_tune.analysis.sampled.SampledLoop`).

What it does not cover: the rounding of the arithmetic itself (each product
and sum in the step function), which acts as a small noise source, not as a
change of the law.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.sampled import SampledLoop
from ..bench.program import ControllerProgram, PathProgram
from ..exact.poly import Poly, padd, pmul, pscale, taylor_shift, trim
from ..exact.rational import Q
from ..model.controllers import Controller
from ..model.gains import Gains
from ..model.implementation import DiscreteLaw
from ..model.problem import Problem
from ..model.zoh import zoh_plant_delta

__all__ = ["FlashedCertificate", "certify_program", "flashed_law"]

_SIGN = {"d": 1, "t": -1, "q": -1, "a": 1}


@dataclass(frozen=True)
class FlashedCertificate:
    """The verdict on the exported coefficients in the header's precision.

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float32"``: the precision the coefficients were rounded to.
    stable : bool
        Exact Schur stability of the sampled loop with the rounded law.
    passive : bool
        Stable and ``Re Z >= 0`` proved on ``band_hz``.
    decided : bool
        False when the passivity proof ran out of budget.
    band_hz : (float, float)
        Certified band, Hz.
    min_re_z : float
        Smallest Re Z on the band (float estimate), N m s/rad.
    min_re_z_hz : float
        Where, Hz.
    spectral_radius : float
        Largest closed-loop pole magnitude (:meth:`~sea_tune.analysis.sampled.SampledLoop.spectral_radius`; < 1 is stable).
    reason : str
    """

    precision: str
    stable: bool
    passive: bool
    decided: bool
    band_hz: tuple[float, float]
    min_re_z: float
    min_re_z_hz: float
    spectral_radius: float
    reason: str

    @property
    def ok(self) -> bool:
        """Stable and passive: the certificate holds for what is flashed."""
        return self.stable and self.passive

    def to_dict(self) -> dict[str, Any]:
        return {"precision": self.precision, "stable": self.stable, "passive": self.passive,
                "decided": self.decided, "band_hz": list(self.band_hz), "min_re_z": self.min_re_z,
                "min_re_z_hz": self.min_re_z_hz, "spectral_radius": self.spectral_radius,
                "reason": self.reason, "coefficients": "the exported literals, rounded to " + self.precision}


def _round(x: float, single: bool) -> Any:
    """The exact rational of the value the compiler stores for the literal of ``x``."""
    return Q(float(np.float32(x))) if single else Q(float(x))


def _path_tf(p: PathProgram, single: bool) -> tuple[Poly, Poly]:
    """``gain * S(z)`` of one path as exact (num, den) ascending in z, from its rounded literals."""
    num: Poly = [_round(p.gain, single)]
    den: Poly = [Q(1)]
    for b0, b1, b2, a1, a2 in p.sections:
        b = [_round(c, single) for c in (b0, b1, b2)]
        a = [_round(c, single) for c in (a1, a2)]
        if b[2] == 0 and a[1] == 0:  # a first-order section: (b0 z + b1) / (z + a1)
            num, den = pmul(num, [b[1], b[0]]), pmul(den, [a[0], Q(1)])
        else:
            num, den = pmul(num, [b[2], b[1], b[0]]), pmul(den, [a[1], a[0], Q(1)])
    return num, den


def flashed_law(prog: ControllerProgram, *, single: bool) -> DiscreteLaw:
    """The discrete law the header computes, from its literals (``single``: the CMSIS variant's float32 law paths).

    MRAC's adaptation signals and terms run in double in both variants; its
    torque path gets ``c_hat + b_hat * deriv(z)`` at the adaptive terms'
    start values (with the adaptation frozen the program is this linear law).
    """
    tfs: dict[str, tuple[Poly, Poly]] = {k: ([Q(0)], [Q(1)]) for k in _SIGN}
    for p in prog.law_paths:
        tfs[p.name] = _path_tf(p, single)
    ad = prog.adaptation
    if ad is not None:
        dn, dd = _path_tf(prog.path("deriv"), False)
        n, d = tfs["t"]
        extra = padd(pscale(dd, Q(ad.c0)), pscale(dn, Q(ad.b0)))
        tfs["t"] = (padd(pmul(n, dd), pmul(extra, d)), pmul(d, dd))
    den: Poly = [Q(1)]
    for _, d in tfs.values():
        den = pmul(den, d)
    paths: dict[str, tuple[Poly, Poly]] = {}
    nums: dict[str, Poly] = {}
    for k, (n, d) in tfs.items():
        n = pscale(n, Q(_SIGN[k]))
        others: Poly = [Q(1)]
        for k2, (_, d2) in tfs.items():
            if k2 != k:
                others = pmul(others, d2)
        paths[k] = (trim(list(n)), d)
        nums[k] = trim(pmul(n, others))
    return DiscreteLaw(1 / Q(prog.sample_hz), prog.delay_samples, paths, trim(den), nums)


def _floated(law: DiscreteLaw) -> DiscreteLaw:
    f = lambda p: [float(c) for c in p]  # noqa: E731
    return DiscreteLaw(float(law.period_s), law.delay_samples, {k: (f(n), f(d)) for k, (n, d) in law.paths.items()},
                       f(law.den), {k: f(v) for k, v in law.nums.items()})


class FlashedLoop(SampledLoop):
    """The sampled loop with a given exact law (the flashed one) in place of the controller's own."""

    def __init__(self, controller: Controller, problem: Problem, gains: Gains, law: DiscreteLaw) -> None:
        super().__init__(controller, problem, gains)
        self._exact_law = law  # type: ignore[misc]  (a cached_property, set once here)
        self.law = _floated(law)
        a, nd, nq = zoh_plant_delta(self.plant, self.period_s)
        polys = {"L": law.den, **law.nums}
        delta = {k: np.asarray([float(c) for c in taylor_shift(v)][::-1], float) for k, v in polys.items()}
        delta.update({k: np.asarray([float(c) for c in v][::-1], float) for k, v in (("A", a), ("Nd", nd), ("Nq", nq))})
        self._delta_polys = delta  # type: ignore[misc]


def certify_program(prog: ControllerProgram, controller: Controller, problem: Problem, gains: Gains, *,
                    single: bool) -> FlashedCertificate:
    """Prove stability and passivity of the loop the header's rounded coefficients make (see the module docstring)."""
    loop = FlashedLoop(controller, problem, gains, flashed_law(prog, single=single))
    pas = loop.passivity()
    rho = loop.spectral_radius()  # the square-free part's roots: the law repeats its sections' factors
    return FlashedCertificate("float32" if single else "double", bool(pas.stable), bool(pas.passive), bool(pas.decided),
                              (float(pas.band_hz[0]), float(pas.band_hz[1])), float(pas.min_re_z),
                              float(pas.min_re_z_hz), rho, pas.reason)
