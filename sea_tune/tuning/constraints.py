"""The constraints of a tuning problem: their kinds, and the polynomials and quantities they are made of.

Every frequency-domain requirement of a tuning spec is a ratio of two
polynomials in ``x = w^2`` compared with a constant on a frequency band:
``a(x) - c b(x) >= 0`` (or ``<= 0``) for ``x`` in ``[x_lo, x_hi]``. The
polynomials are built by :func:`x_polys` from the closed loop, with the same
code for CasADi symbols (the NLP backend evaluates them on a grid) and for
exact rationals (:mod:`sea_tune.tuning.verify` decides them exactly); the
sampled loop's counterparts are :func:`sampled_quantities`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

from ..exact.poly import Poly, abs2, pmul, pscale, psub, re_product_conj
from ..model.controllers import ClosedLoopPolys


class ConstraintKind(Enum):
    """What a constraint requires; its value is the constraint's name (``noise:<sensor>`` for :attr:`NOISE`)."""

    #: |H| = |H(0)|/sqrt 2 at the target bandwidth (an equality)
    BANDWIDTH_EQ = "bandwidth_eq"
    #: |H| >= |H(0)|/sqrt 2 below the bandwidth window
    BANDWIDTH_LOW = "bandwidth_low"
    #: |H| < |H(0)|/sqrt 2 above the bandwidth window
    BANDWIDTH_HIGH = "bandwidth_high"
    #: the resonance peak of |H|/|H(0)|
    RESONANCE_PEAK = "resonance_peak"
    #: one sensor's noise ASD through T (the constraint names the sensor)
    NOISE = "noise"
    #: the total noise RMS over the noise band: a bound on a mean, not at each frequency
    NOISE_RMS = "noise_rms"
    #: the tracking error |1 - H| on the tracking band
    TRACKING = "tracking"
    #: |Z| <= c |Z_reference| on the impedance band (c = 10^(impedance_excess_db / 20), squared)
    IMPEDANCE_EXCESS = "impedance_excess"
    #: Re Z >= 0 on the passivity band
    PASSIVITY = "passivity"
    #: Re Z >= margin on the margin band
    PASSIVITY_MARGIN = "passivity_margin"
    #: the torque step's response y(t) <= c y_ss at the constraint's times (c = 1 + overshoot/100)
    STEP_OVERSHOOT = "overshoot"
    #: |y(t) - y_ss| <= c y_ss at the constraint's times, all from the settling time on (c = the settling band)
    STEP_SETTLING = "settling_time"
    #: y(t) >= c y_ss at the rise time (c = 0.9: 90 % of the final value by then)
    STEP_RISE = "rise_time"


#: the three parts of the bandwidth target (reported together as "bandwidth")
BANDWIDTH_KINDS = frozenset({ConstraintKind.BANDWIDTH_EQ, ConstraintKind.BANDWIDTH_LOW, ConstraintKind.BANDWIDTH_HIGH})
#: stability-type requirements: on Re Z, normalised by |Z|, in every scenario
PASSIVITY_KINDS = frozenset({ConstraintKind.PASSIVITY, ConstraintKind.PASSIVITY_MARGIN})
#: the step-response requirements: on the time grid ``times_s``, not on a frequency band (nominal model only)
STEP_KINDS = frozenset({ConstraintKind.STEP_OVERSHOOT, ConstraintKind.STEP_SETTLING, ConstraintKind.STEP_RISE})


def x_polys(cl: ClosedLoopPolys, sensors: tuple[str, ...]) -> dict[str, Poly]:
    """The polynomials in ``x = w^2`` the constraints are made of (generic number type).

    ``h2n/h2d`` is ``|H|^2/|H(0)|^2``; ``zr/zd2`` is ``Re Z``; ``zn2/zd2`` is
    ``|Z|^2``; ``t2_<sensor>/td2`` is ``|T|^2``; ``e2n/e2d`` is ``|1 - H|^2``.
    (Z and the noise sensitivities share the denominator ``char``, so ``td2``
    is ``zd2``.) :func:`sampled_quantities` gives the same names for the
    sampled loop.
    """
    n0, d0 = cl.h_num[0], cl.h_den[0]
    hn2, hd2 = abs2(cl.h_num), abs2(cl.h_den)
    out = {
        "h2n": pscale(hn2, d0 * d0),
        "h2d": pscale(hd2, n0 * n0),
        "zr": re_product_conj(cl.z_num, cl.char),
        "zn2": abs2(cl.z_num),
        "zd2": abs2(cl.char),
        "td2": abs2(cl.char),
        "e2n": abs2(psub(cl.h_den, cl.h_num)),
        "e2d": hd2,
    }
    for s in sensors:
        out[f"t2_{s}"] = abs2(cl.t_num[s])
    return out


def sampled_quantities(fr: Mapping[str, tuple[Any, Any]], dc: tuple[Any, Any], conj: Any,
                       ref: Mapping[str, tuple[Any, Any]] | None = None) -> dict[str, Any]:
    """The quantities of :func:`x_polys`, for the sampled loop, from its (numerator, denominator) pairs.

    ``fr`` is :func:`sea_tune.analysis.fractions.loop_fractions` output at some
    frequencies (any number type: numpy, arb series, CasADi pairs), ``dc`` the
    numerator and denominator of H at DC, ``conj`` the conjugation of that
    type, ``ref`` the reference loop's fractions at the same frequencies (its
    H for the tracking constraint, its Z, where given, for the impedance excess). Each value's *real part* is the quantity (the
    imaginary parts of ``x conj x`` vanish). Everything is a product of entire
    functions: no division.
    """
    nh, dh = fr["H"]
    nz, dz = fr["Z"]
    n0, d0 = dc
    eh = dh - nh
    out = {
        "h2n": nh * conj(nh) * (d0 * d0),
        "h2d": dh * conj(dh) * (n0 * n0),
        "zr": nz * conj(dz),
        "zn2": nz * conj(nz),
        "zd2": dz * conj(dz),
        "td2": dh * conj(dh),  # the noise sensitivities share H's denominator P char
        "e2n": eh * conj(eh),
        "e2d": dh * conj(dh),
    }
    for key, (nt, _) in fr.items():
        if key.startswith("T:"):
            out[f"t2_{key[2:]}"] = nt * conj(nt)
    if ref is not None:
        rn, rd = ref["H"]
        re_ = rd - rn
        out["ref_e2n"] = re_ * conj(re_)
        out["ref_e2d"] = rd * conj(rd)
        if "Z" in ref:
            zn, zd = ref["Z"]
            out["ref_zn2"] = zn * conj(zn)
            out["ref_zd2"] = zd * conj(zd)
    return out


@dataclass(frozen=True)
class Constraint:
    """``a(x) - c b(x) (>= or <=) 0`` on ``[lo_hz, hi_hz]`` (``hi_hz = inf`` allowed).

    Attributes
    ----------
    kind : ConstraintKind
        What it requires; the properties below follow from it.
    words : str
        The requirement in words, for reports.
    a, b : str
        Keys of :func:`x_polys` (or of :func:`sampled_quantities`).
    c : float
        The bound (squared for magnitudes; 0 for passivity).
    sense : {">=", "<="}
    lo_hz, hi_hz : float
        Band, Hz; ``lo_hz == hi_hz`` is a single frequency.
    extra_a, extra_b : tuple of float or str, optional
        Fixed polynomials (ascending, in x) multiplying ``a`` and ``b``: the
        reference curve of a tracking constraint, the reference's ``|Z|^2`` of
        an impedance excess. For the sampled loop they are names of
        :func:`sampled_quantities` instead (``"ref_e2d"``, ``"ref_zd2"``, ...).
    sensor : str, optional
        The sensor of a :attr:`ConstraintKind.NOISE` constraint.
    times_s : tuple of float, optional
        The initial time grid (s) of a step-response constraint (:data:`STEP_KINDS`);
        its band fields are then unused (0).
    knot_s : float, optional
        The knot spacing (s) of the NLP's step recursion: the sampling period on the
        sampled loop; on the ideal loop a fraction of the reference's peak time.
    """

    kind: ConstraintKind
    words: str
    a: str
    b: str
    c: float
    sense: str
    lo_hz: float
    hi_hz: float
    extra_a: tuple[Any, ...] | str | None = None
    extra_b: tuple[Any, ...] | str | None = None
    sensor: str | None = None
    times_s: tuple[float, ...] | None = None
    knot_s: float | None = None

    @property
    def timed(self) -> bool:
        """A step-response constraint: rows at times (s) of the step response, cut in time, proved by
        :func:`~sea_tune.analysis.step_proof.prove_step`."""
        return self.kind in STEP_KINDS

    @property
    def name(self) -> str:
        """Identifier used in ``binding``, in checks and in conflict reports (``noise:<sensor>`` for a noise budget)."""
        return f"noise:{self.sensor}" if self.kind is ConstraintKind.NOISE else self.kind.value

    @property
    def uses_reference_z(self) -> bool:
        """Compares |Z| with the reference design's (:attr:`ConstraintKind.IMPEDANCE_EXCESS`): the sampled loop's
        reference data are that design's, not the torque-transfer budgets' (an add-on's inner loop)."""
        return self.kind is ConstraintKind.IMPEDANCE_EXCESS

    @property
    def passivity_like(self) -> bool:
        """Normalised by ``|Z|`` rather than ``c b`` (``c`` may be 0)."""
        return self.kind in PASSIVITY_KINDS

    @property
    def every_scenario(self) -> bool:
        """Must hold in every scenario of the spec (passivity and its margin), not only on the nominal model."""
        return self.kind in PASSIVITY_KINDS

    @property
    def integral(self) -> bool:
        """Not a bound at each frequency but one on a mean over the band (:attr:`ConstraintKind.NOISE_RMS`).

        The total noise PSD ``sum_s mean |T_s|^2 sigma_s^2`` on the nodes
        :attr:`~sea_tune.tuning.formulation.Resolved.rms_hz` is at most ``c``
        (``a`` and ``b`` unused). It has no grid to cut; its check is the
        report's integral.
        """
        return self.kind is ConstraintKind.NOISE_RMS

    @property
    def equality(self) -> bool:
        """Met with equality (the bandwidth at a single target), so that its check is the band's two sides."""
        return self.kind is ConstraintKind.BANDWIDTH_EQ

    def polys(self, xp: Mapping[str, Poly], as_float: bool = False) -> tuple[Poly, Poly]:
        """``(a, b)`` for this constraint from :func:`x_polys` output.

        ``as_float`` converts the fixed reference polynomials to floats, for
        symbolic (CasADi) ``xp``.
        """
        a, b = xp[self.a], xp[self.b]
        conv = (lambda p: [float(c) for c in p]) if as_float else list  # noqa: E731
        if self.extra_a is not None:
            a = pmul(a, conv(self.extra_a))
        if self.extra_b is not None:
            b = pmul(b, conv(self.extra_b))
        return a, b

    def quantities(self, q: Mapping[str, Any]) -> tuple[Any, Any]:
        """``(a, b)`` from :func:`sampled_quantities` output (the sampled loop's counterpart of :meth:`polys`)."""
        a, b = q[self.a], q[self.b]
        if isinstance(self.extra_a, str):
            a = a * q[self.extra_a]
        if isinstance(self.extra_b, str):
            b = b * q[self.extra_b]
        return a, b

    @property
    def point(self) -> bool:
        """A single frequency, not a band."""
        return self.lo_hz == self.hi_hz
