"""The controller as a program: each sensor path as second-order sections, plus MRAC's adaptation.

The bench's inner loop and the firmware export (:mod:`sea_tune.export.firmware`)
both run this one description, which is read off the implementation model
(:mod:`sea_tune.model.implementation`): the controller's block form in the
sampled operator domain (:class:`~sea_tune.model.implementation.SampledOps`)
gives each path's numerator and its denominator as a product of named
factors (integrators, derivative filters, Tustin blocks). The poles are the
roots of those small factors, so repeated factors (two leaky integrators at
``z = a``) stay exact instead of being found again, with ``sqrt(eps)``
accuracy, from the multiplied-out polynomial.

**Arithmetic** (the same in the bench and in the C step function)::

    u = sum_p  g_p * S_p(x_p)            x_p the path's input, g_p its signed gain
    S(x): for each section, direct form II transposed,
          y = b0 x + s0;  s0 = b1 x - a1 y + s1;  s1 = b2 x - a2 y

with the signs of :class:`~sea_tune.model.implementation.Paths`
(``tau_m = d tau_d - t tau_k - q q_dot + a theta_ddot``) folded into ``g_p``.

**MRAC** (paper Section 2, Calanca) runs its adaptation laws in time. The
law's paths are built at ``b_hat = c_hat = 0`` and the adaptive terms are
added, ``u += c_hat tau_k + b_hat tau_k'``, with ``tau_k'`` the law's own
filtered torque derivative. With ``tau_r = H_r tau_d`` and ``e = tau_k' -
tau_r' + lambda (tau_k - tau_r)``, forward Euler at the sample period ``T``::

    c_hat <- c_hat - T rho (e tau_k + sigma c_hat)
    b_hat <- b_hat - T rho (e tau_k' + sigma b_hat)      (off by default, as in the paper)

The paper prints ``omega_d^2`` where ``lambda`` stands; that term is not
dimensionally consistent (``tau_k'`` is N m/s, ``omega_d^2 tau_k`` N m/s^2), and its appendix
derives the law from Calanca's sliding variable ``e' + lambda e`` with
``lambda = omega_d``, which is what runs here. With the adaptation frozen
the program is exactly the linear law at the gains' ``b_hat``, ``c_hat``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np

from ..errors import ParameterError
from ..model.controllers import MRAC, Controller, ExactPlant, exact_gains, gains_mapping, get_controller
from ..model.gains import Gains, MRACGains
from ..model.implementation import Frac, Implementation, SampledOps
from ..model.plant import Plant
from ..units import hz_to_rad

__all__ = ["INPUTS", "Adaptation", "ControllerProgram", "PathProgram", "build_program", "frac_sections"]

#: the program's inputs, in order: the desired torque and the three measured signals
INPUTS = ("tau_d", "tau_k", "q_dot", "theta_ddot")
_PATH_INPUT = {"d": 0, "t": 1, "q": 2, "a": 3}
_PATH_SIGN = {"d": 1.0, "t": -1.0, "q": -1.0, "a": 1.0}

Section = tuple[float, float, float, float, float]  # b0, b1, b2, a1, a2 (a0 = 1)

#: how far a path's cascade may be from its law (relative, on the unit circle) before it is refused. Direct-form
#: coefficients carry a pair of poles or zeros at distance d from z = 1 only to about eps / d^2 there, so the
#: longest cascades reach 1e-9 (cpid-dob's torque path: 1.1e-9 near 0.002 Hz; fsfm-dob 4.8e-10; the paper's
#: nine at most 4.5e-11, cpid). 1e-8 is a hundredth of the 1e-6 the linear bench is held to against the
#: analysis, and a path really too ill-conditioned for biquads is off by far more.
SECTION_TOLERANCE = 1e-8


@dataclass(frozen=True)
class PathProgram:
    """One path of the controller: ``y = gain * S(x)`` with ``S`` a cascade of biquads.

    Attributes
    ----------
    name : str
        ``"d"``, ``"t"``, ``"q"``, ``"a"`` (law paths) or ``"ref"``, ``"ref_rate"``,
        ``"deriv"`` (MRAC's adaptation signals).
    input : int
        Index into :data:`INPUTS`.
    gain : float
        Gain with the path's sign folded in (1 for the adaptation signals).
    sections : tuple of (b0, b1, b2, a1, a2)
        Second-order sections, ``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``.
    """

    name: str
    input: int
    gain: float
    sections: tuple[Section, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "input": INPUTS[self.input], "gain": self.gain,
                "sections": [list(s) for s in self.sections]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PathProgram:
        return cls(d["name"], INPUTS.index(d["input"]), float(d["gain"]),
                   tuple(tuple(float(c) for c in s) for s in d["sections"]))  # type: ignore[misc]


@dataclass(frozen=True)
class Adaptation:
    """MRAC's adaptation laws (see the module docstring).

    Attributes
    ----------
    rho : float
        Adaptation rate, 1/s per (N m)^2 as the paper's law is written.
    sigma : float
        Leakage of the adaptive terms.
    lam : float
        Weight of the torque error in the sliding variable, rad/s (``omega_d``).
    adapt_c, adapt_b : bool
        Whether ``c_hat`` and ``b_hat`` adapt; frozen ones keep their initial value.
    c0, b0 : float
        Initial (and, frozen, constant) ``c_hat`` and ``b_hat`` (s).
    """

    rho: float
    sigma: float
    lam: float
    adapt_c: bool
    adapt_b: bool
    c0: float
    b0: float

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Adaptation:
        return cls(**d)


@dataclass(frozen=True)
class ControllerProgram:
    """The whole discrete-time controller as plain data (JSON-able).

    Attributes
    ----------
    controller : str
    sample_hz : float
    delay_samples : int
        Loop delay the design assumes (measured on the hardware, not added by the program).
    integrator_leak, torque_derivative_filter_hz : float
        The implementation settings the sections were built from.
    paths : tuple of PathProgram
        The law's paths first, then (MRAC only) ``ref``, ``ref_rate``, ``deriv``.
    adaptation : Adaptation or None
    """

    controller: str
    sample_hz: float
    delay_samples: int
    integrator_leak: float
    torque_derivative_filter_hz: float
    paths: tuple[PathProgram, ...]
    adaptation: Adaptation | None = None

    @property
    def law_paths(self) -> tuple[PathProgram, ...]:
        return tuple(p for p in self.paths if p.name in _PATH_INPUT)

    def path(self, name: str) -> PathProgram:
        for p in self.paths:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "controller": self.controller,
            "sample_hz": self.sample_hz,
            "delay_samples": self.delay_samples,
            "integrator_leak": self.integrator_leak,
            "torque_derivative_filter_hz": self.torque_derivative_filter_hz,
            "paths": [p.to_dict() for p in self.paths],
            "adaptation": None if self.adaptation is None else self.adaptation.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ControllerProgram:
        ad = d.get("adaptation")
        return cls(d["controller"], float(d["sample_hz"]), int(d["delay_samples"]), float(d["integrator_leak"]),
                   float(d["torque_derivative_filter_hz"]), tuple(PathProgram.from_dict(p) for p in d["paths"]),
                   None if ad is None else Adaptation.from_dict(ad))


# --------------------------------------------------------------- sections


def frac_sections(f: Frac, ops: SampledOps, *, check: bool = True) -> tuple[float, tuple[Section, ...]]:
    """A path of the block form as a gain and second-order sections.

    Poles come from each named denominator factor separately (repeated by
    multiplicity), zeros from the numerator; the pairing is scipy's
    ``zpk2sos(pairing="nearest")`` (each pole pair with its nearest zeros,
    which keeps single-precision cascades accurate near ``z = 1``).

    Raises
    ------
    ParameterError
        If the cascade does not reproduce the path's response to
        :data:`SECTION_TOLERANCE` relative on a grid up to Nyquist (an
        ill-conditioned path).
    """
    from ..model.sos import zpk2sos  # scipy's, step for step, without importing scipy.signal (1 s)

    num = list(f.num)
    while len(num) > 1 and num[-1] == 0:
        num.pop()
    if not any(c != 0 for c in num):
        return 0.0, ()
    poles: list[complex] = []
    for key, mult in f.den.items():
        poles += _roots(list(ops.factors[key])) * mult
    lead_den: Any = 1
    for k, m in f.den.items():
        lead_den = lead_den * ops.factors[k][-1] ** m
    zeros = np.asarray(_roots(num), complex)
    gain = float(num[-1] / lead_den)
    if not poles and zeros.size == 0:
        return gain, ()
    sos = zpk2sos(zeros, np.asarray(poles), 1.0)
    sections = tuple(sec for s in sos for sec in _split_real((float(s[0]), float(s[1]), float(s[2]),
                                                                float(s[4]), float(s[5]))))
    if check:
        _check_sections(num, [(list(ops.factors[k]), m) for k, m in f.den.items()], gain, sections)
    return gain, sections  # type: ignore[return-value]


def _split_real(s: Section) -> tuple[Section, ...]:
    """A biquad with two real poles and two real zeros as two first-order sections.

    Two real poles in one biquad, ``1 - 2a z^-1 + a^2 z^-2`` for a double leaky
    integrator at ``a = 0.999``, lose the pole to ``sqrt(eps)`` in single
    precision (a quarter of ``1 - a`` in float32); one pole per section keeps
    it to ``eps``. Each pole keeps the zero nearest to it.
    """
    b0, b1, b2, a1, a2 = s
    disc_p, disc_z = a1 * a1 - 4 * a2, b1 * b1 - 4 * b0 * b2
    if a2 == 0.0 or b0 == 0.0 or disc_p < 0.0 or disc_z < 0.0:
        return (s,)
    r = np.sqrt(disc_p)
    p1, p2 = (-a1 + r) / 2, (-a1 - r) / 2  # roots of z^2 + a1 z + a2
    rz = np.sqrt(disc_z)
    z1, z2 = (-b1 + rz) / (2 * b0), (-b1 - rz) / (2 * b0)
    if abs(z1 - p1) + abs(z2 - p2) > abs(z1 - p2) + abs(z2 - p1):
        z1, z2 = z2, z1
    return ((b0, -b0 * float(z1), 0.0, -float(p1), 0.0), (1.0, -float(z2), 0.0, -float(p2), 0.0))


def _mpf(c: Any) -> Any:
    """A coefficient (float or exact rational) as an mpmath number, exactly."""
    import mpmath

    if hasattr(c, "numerator") and not isinstance(c, float):
        return mpmath.mpf(int(c.numerator)) / int(c.denominator)
    return mpmath.mpf(float(c))


def _roots(p: list[Any]) -> list[complex]:
    """Roots of ``p`` (ascending; floats or exact rationals) to 40 digits, then rounded.

    The numerators of cascaded paths have nearly double zeros near ``z = 1``
    (two PI zeros), which float root finders get only to ``sqrt(eps)``.
    """
    import mpmath

    p = list(p)
    while len(p) > 1 and p[-1] == 0:
        p.pop()
    if len(p) < 2:
        return []
    with mpmath.workdps(40), warnings.catch_warnings():
        # mpmath 1.4 deprecates descending order in favour of asc=True, which 1.3 lacks
        warnings.simplefilter("ignore", DeprecationWarning)
        r = mpmath.polyroots([_mpf(c) for c in reversed(p)], maxsteps=200, extraprec=200)
    out = [complex(x) for x in r]
    # exact conjugate pairs, so the sections come out real
    return [complex(z.real, 0.0) if abs(z.imag) <= 1e-14 * max(1.0, abs(z)) else z for z in out]


def sections_response(gain: float, sections: tuple[Section, ...], zinv: np.ndarray) -> np.ndarray:
    """``gain * S(z)`` at ``zinv = z^-1``."""
    h = np.full_like(zinv, gain, dtype=complex)
    for b0, b1, b2, a1, a2 in sections:
        h *= (b0 + b1 * zinv + b2 * zinv**2) / (1 + a1 * zinv + a2 * zinv**2)
    return h


def _check_sections(num: list[Any], den: list[tuple[list[Any], int]], gain: float,
                    sections: tuple[Section, ...]) -> None:
    """The cascade against the path's numerator and denominator factors, evaluated to 40 digits.

    Near ``z = 1`` a float polyval loses six digits, and so would the
    multiplied-out denominator; the factors and 40 digits leave only the
    rounding of the sections to see.
    """
    import mpmath

    th = np.logspace(-6, 0, 120) * np.pi * 0.999
    got = sections_response(gain, sections, np.exp(-1j * th))
    with mpmath.workdps(40):
        def ev(p: list[Any], z: Any) -> Any:
            acc = mpmath.mpf(0)
            for c in reversed(p):
                acc = acc * z + _mpf(c)
            return acc
        ref = []
        for t in th:
            z = mpmath.expj(mpmath.mpf(float(t)))
            d = mpmath.mpf(1)
            for fac, m in den:
                d *= ev(fac, z) ** m
            ref.append(complex(ev(num, z) / d))
    ref_a = np.asarray(ref)
    err = float(np.max(np.abs(got - ref_a) / np.abs(ref_a)))
    if not err <= SECTION_TOLERANCE:
        raise ParameterError(
            f"internal: the second-order sections of a controller path differ from its polynomial by {err:.2g} "
            "relative; the path is too ill-conditioned to realise (check the gains)"
        )


# ---------------------------------------------------------------- program


def build_program(controller: Controller | str, plant: Plant, gains: Gains, impl: Implementation, *,
                  adapt: bool = True, adapt_b: bool = False) -> ControllerProgram:
    """The controller of the implementation model as a program (see the module docstring).

    Parameters
    ----------
    controller : Controller or str
    plant : Plant
    gains : Gains
    impl : Implementation
    adapt : bool
        MRAC only: run ``c_hat``'s adaptation law (``False`` freezes it at ``gains.c_hat``).
    adapt_b : bool
        MRAC only: also adapt ``b_hat`` (the paper switched it off: it destabilised the rig).
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    if not isinstance(gains, ctrl.gains_type):
        raise ParameterError(f"{ctrl.name} takes {ctrl.gains_type.__name__}, got {type(gains).__name__}")
    mrac = isinstance(ctrl, MRAC)
    law_gains = replace(gains, b_hat=0.0, c_hat=0.0) if mrac else gains
    # exact rational coefficients (of the float parameters): the numerators of summed paths (DOB, cpid)
    # cancel near z = 1, where float arithmetic would leave them 1e-8 off the law
    ops = SampledOps(impl, exact=True)
    g = exact_gains(gains_mapping(law_gains))
    blocks = ctrl.blocks(ExactPlant(plant), g, ops)
    paths = []
    for name, f in blocks.items():
        gain, secs = frac_sections(f, ops)
        if gain != 0.0:
            paths.append(PathProgram(name, _PATH_INPUT[name], _PATH_SIGN[name] * gain, secs))
    adaptation = None
    if mrac:
        num, den = MRAC.reference_model(g)
        for name, f, inp in (("ref", ops.filt(num, den), 0), ("ref_rate", ops.filt([0, num[0]], den), 0),
                             ("deriv", ops.deriv(), 1)):
            gain, secs = frac_sections(f, ops)
            paths.append(PathProgram(name, inp, gain, secs))
        mg = cast(MRACGains, gains)
        adaptation = Adaptation(rho=mg.rho, sigma=mg.sigma, lam=hz_to_rad(mg.reference_hz),
                                adapt_c=adapt, adapt_b=adapt and adapt_b, c0=mg.c_hat, b0=mg.b_hat)
    return ControllerProgram(ctrl.name, impl.sample_hz, impl.delay_samples, impl.integrator_leak,
                             impl.torque_derivative_filter_hz, tuple(paths), adaptation)
