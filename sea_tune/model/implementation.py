"""The controller as it runs on a drive: sampled, delayed, with filtered derivatives and leaky integrators.

This module is the one description of the discrete-time controller. The
analysis (:mod:`sea_tune.analysis.sampled`), the time-domain test bench and
the firmware export all take it from here; the plant's side of the sampled
loop (the zero-order hold) is :mod:`sea_tune.model.zoh`.

**The implementation model** (the paper's Section 4, "Controller implementation"):

* sensors are sampled every ``T = 1/sample_hz``; the motor torque is held
  (zero-order hold) and applied ``delay_samples`` samples later; the plant
  stays continuous;
* each law is discretised with the bilinear (Tustin) transform without
  pre-warping, ``s -> (2/T)(z - 1)/(z + 1)``;
* every derivative of the measured torque or of the torque error is
  implemented as ``s B(s)``, with ``B`` the 2nd-order Butterworth low-pass at
  ``torque_derivative_filter_hz``, then discretised;
* every integrator ``1/s`` is the leaky ``y_k = a y_{k-1} + T u_k``, that is
  ``T z / (z - a)``;
* proper blocks (the add-ons' Q filters, the DOB's ``Q H_n^-1`` and
  ``(1 - alpha Q)^-1`` with ``H_n`` the inner controller's ideal continuous
  closed loop, MRAC's ``K_C s H_r``) are discretised as they are and not
  filtered again.

Each controller writes its law once more in *block form*
(:meth:`~sea_tune.model.controllers.Controller.blocks`): four transfer
functions from ``tau_d``, the measured torque, motor velocity and output
acceleration to the motor torque, built from three atoms (integrator, torque
derivative, proper filter). An *operator domain* interprets the atoms:
:class:`SampledOps` gives the implementation above, :class:`ContinuousOps`
gives the ideal continuous law, which the tests check against the
controller's polynomial (RST) law. Coefficients may be floats, CasADi
symbols or exact rationals, as everywhere in the model.

Denominators are kept as products of named factors, so that sums take the
least common multiple of their factors (``PI * PID`` and ``PI`` share the
integrator's factor); the common denominator of the four paths is then the
controller's characteristic polynomial without spurious repeated factors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import count
from typing import Any

from .. import _validate as v
from ..errors import ParameterError
from ..exact.discrete import binomial_substitute
from ..exact.poly import Poly, padd, pmul, pscale
from ..exact.rational import Q, is_exact, lift
from ..units import hz_to_rad

__all__ = [
    "ContinuousOps",
    "DiscreteLaw",
    "Frac",
    "Implementation",
    "Paths",
    "SampledOps",
    "tustin",
]


# ------------------------------------------------------------------ settings


@dataclass(frozen=True)
class Implementation:
    """How the controller runs: the ``[implementation]`` table of a problem file.

    Parameters
    ----------
    sample_hz : float
        Controller rate, Hz.
    delay_samples : int
        Whole samples from sampling the sensors to the torque reaching the
        motor, beyond the zero-order hold.
    torque_derivative_filter_hz : float
        Cut-off of the 2nd-order Butterworth on every derivative of torque, Hz.
    integrator_leak : float
        Per-sample leak ``a`` of every integrator, ``y_k = a y_{k-1} + T u_k``;
        in (0, 1], where 1 is no leak.
    passivity_band_hz : float, optional
        Upper end of the band ``[0, f_p]`` on which passivity is certified,
        Hz; default ``sample_hz / 20``. At most the Nyquist frequency.
    """

    sample_hz: float = 1000.0
    delay_samples: int = 1
    torque_derivative_filter_hz: float = 160.0
    integrator_leak: float = 0.999
    passivity_band_hz: float | None = None

    def __post_init__(self) -> None:
        fs = v.positive("implementation.sample_hz", self.sample_hz, "give the controller rate in Hz", limit="frequency")
        object.__setattr__(self, "sample_hz", fs)
        n = self.delay_samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ParameterError(f"implementation.delay_samples must be a whole number of samples >= 0, got {n!r}")
        v.within("implementation.delay_samples", n, "delay_samples")
        fd = v.positive("implementation.torque_derivative_filter_hz", self.torque_derivative_filter_hz, limit="frequency")
        if fd >= fs / 2:
            raise ParameterError(
                f"implementation.torque_derivative_filter_hz = {fd:g} must be below the Nyquist frequency "
                f"{fs / 2:g} Hz (sample_hz / 2)"
            )
        object.__setattr__(self, "torque_derivative_filter_hz", fd)
        a = v.positive("implementation.integrator_leak", self.integrator_leak, "the leak a lies in (0, 1]; 1 is no leak")
        if a > 1.0:
            raise ParameterError(f"implementation.integrator_leak must be at most 1 (1 is no leak), got {a!r}")
        object.__setattr__(self, "integrator_leak", a)
        if self.passivity_band_hz is not None:
            fp = v.positive("implementation.passivity_band_hz", self.passivity_band_hz, limit="frequency")
            if fp > fs / 2:
                raise ParameterError(
                    f"implementation.passivity_band_hz = {fp:g} must be at most the Nyquist frequency {fs / 2:g} Hz"
                )
            object.__setattr__(self, "passivity_band_hz", fp)

    @property
    def period_s(self) -> float:
        """Sample period T, s."""
        return 1.0 / self.sample_hz

    @property
    def nyquist_hz(self) -> float:
        """Nyquist frequency, Hz: the fundamental-response model is valid below it."""
        return self.sample_hz / 2.0

    @property
    def passivity_hz(self) -> float:
        """Upper end of the certified passivity band, Hz."""
        return self.sample_hz / 20.0 if self.passivity_band_hz is None else self.passivity_band_hz

    def with_delay(self, delay_samples: int) -> Implementation:
        """The same implementation with another delay."""
        from dataclasses import replace

        return replace(self, delay_samples=delay_samples)

    def to_dict(self) -> dict[str, Any]:
        """The table as plain data (the ``implementation`` echo of every result)."""
        return {
            "sample_hz": self.sample_hz,
            "delay_samples": self.delay_samples,
            "torque_derivative_filter_hz": self.torque_derivative_filter_hz,
            "integrator_leak": self.integrator_leak,
            "passivity_band_hz": self.passivity_hz,
        }


# --------------------------------------------------------------- fractions


class Frac:
    """A rational function: a numerator polynomial over a product of named factor polynomials.

    Sums take the least common multiple of the factors by name, so shared
    factors (an integrator, a filter used in two paths) are not repeated.
    The factor polynomials live in the operator domain that made the atoms.
    """

    __slots__ = ("num", "den", "ops")

    def __init__(self, ops: _Ops, num: Poly, den: Mapping[Any, int] | None = None) -> None:
        self.ops = ops
        self.num = list(num)
        self.den = dict(den or {})

    def _lift(self, other: Any) -> Frac:
        return other if isinstance(other, Frac) else Frac(self.ops, [other])

    def __add__(self, other: Any) -> Frac:
        o = self._lift(other)
        lcm = {k: max(self.den.get(k, 0), o.den.get(k, 0)) for k in {*self.den, *o.den}}
        return Frac(self.ops, padd(self.ops.scaled(self.num, self.den, lcm), self.ops.scaled(o.num, o.den, lcm)), lcm)

    __radd__ = __add__

    def __neg__(self) -> Frac:
        return Frac(self.ops, pscale(self.num, -1), self.den)

    def __sub__(self, other: Any) -> Frac:
        return self + (-self._lift(other))

    def __rsub__(self, other: Any) -> Frac:
        return self._lift(other) - self

    def __mul__(self, other: Any) -> Frac:
        if not isinstance(other, Frac):
            return Frac(self.ops, pscale(self.num, other), self.den)
        den = dict(self.den)
        for k, n in other.den.items():
            den[k] = den.get(k, 0) + n
        return Frac(self.ops, pmul(self.num, other.num), den)

    __rmul__ = __mul__

    def den_poly(self) -> Poly:
        """The denominator as one polynomial."""
        return self.ops.product(self.den)

    def __repr__(self) -> str:
        return f"Frac({self.num!r} / {sorted(map(str, self.den))})"


class _Ops:
    """An operator domain: the meaning of the atoms, and the factor polynomials by name."""

    def __init__(self) -> None:
        self.factors: dict[Any, Poly] = {}
        self._ids = count()

    def const(self, c: Any) -> Frac:
        """A constant gain."""
        return Frac(self, [c])

    def _factor(self, key: Any, poly: Poly) -> Any:
        self.factors.setdefault(key, list(poly))
        return key

    def product(self, den: Mapping[Any, int]) -> Poly:
        """The polynomial of a factor multiset."""
        out: Poly = [1]
        for k in sorted(den, key=str):
            for _ in range(den[k]):
                out = pmul(out, self.factors[k])
        return out

    def scaled(self, num: Poly, den: Mapping[Any, int], lcm: Mapping[Any, int]) -> Poly:
        """``num`` times the factors that ``den`` lacks of ``lcm``."""
        extra = {k: n - den.get(k, 0) for k, n in lcm.items() if n > den.get(k, 0)}
        return pmul(num, self.product(extra)) if extra else list(num)

    def filt(self, num: Sequence[Any], den: Sequence[Any]) -> Frac:  # pragma: no cover - abstract
        """A proper continuous filter ``num(s)/den(s)`` (ascending coefficients)."""
        raise NotImplementedError

    def integ(self) -> Frac:  # pragma: no cover - abstract
        """An integrator of the law (``1/s`` in the ideal law)."""
        raise NotImplementedError

    def deriv(self) -> Frac:  # pragma: no cover - abstract
        """A derivative of the measured torque or torque error (``s`` in the ideal law)."""
        raise NotImplementedError


class ContinuousOps(_Ops):
    """The ideal continuous law: the atoms are ``1/s``, ``s`` and the filters themselves (variable s)."""

    def filt(self, num: Sequence[Any], den: Sequence[Any]) -> Frac:
        return Frac(self, list(num), {self._factor(("filter", next(self._ids)), list(den)): 1})

    def integ(self) -> Frac:
        return Frac(self, [1], {self._factor("s", [0, 1]): 1})

    def deriv(self) -> Frac:
        return Frac(self, [0, 1])


def tustin(num: Sequence[Any], den: Sequence[Any], T: Any, *, delta: bool = False) -> tuple[Poly, Poly]:
    """Bilinear transform of a proper ``num(s)/den(s)``, without pre-warping.

    Substitutes ``s = (2/T)(z - 1)/(z + 1)`` and clears ``(z + 1)^n``, with
    ``n = deg den`` (:func:`~sea_tune.exact.discrete.binomial_substitute`).
    Returns ascending coefficients in z (or, with ``delta=True``, in
    ``w = z - 1``: ``s = (2/T) w/(w + 2)``), the denominator monic. Generic in the coefficient type (floats, symbols,
    rationals).

    The delta basis is the one to compute in floating point: the poles of a
    sampled loop cluster near ``z = 1``, where coefficients in z cancel to
    their last digits and coefficients in ``z - 1`` do not.

    Raises
    ------
    ParameterError
        If ``num`` has a higher degree than ``den`` (an improper block).
    """
    num, den = list(num), list(den)
    while len(num) > 1 and _is_structural_zero(num[-1]):
        num.pop()
    n = len(den) - 1
    if len(num) - 1 > n:
        raise ParameterError("tustin: the block is improper (numerator degree above the denominator's)")
    c = lift(2.0, T) / T
    zm1, zp1 = ([0, 1], [2, 1]) if delta else ([-1, 1], [1, 1])

    def sub(p: Sequence[Any]) -> Poly:
        scaled: Poly = []
        ci: Any = 1  # p_i c^i, the powers of c formed by repeated multiplication
        for pi in p:
            scaled.append(pi * ci)
            ci = ci * c
        return binomial_substitute(scaled, zm1, zp1, n)

    nz, dz = sub(num), sub(den)
    lead = dz[-1]
    return [x / lead for x in nz], [x / lead for x in dz]


def _is_structural_zero(x: Any) -> bool:
    try:
        return bool(x == 0)
    except Exception:  # noqa: BLE001 - a symbolic coefficient is not a structural zero
        return False


class SampledOps(_Ops):
    """The implementation: leaky integrators, filtered torque derivatives, Tustin (variable z).

    Parameters
    ----------
    impl : Implementation
    exact : bool
        Build the atoms from the exact rationals of the settings, for exact
        decisions on the discrete loop.
    delta : bool
        Write every polynomial in ``w = z - 1`` instead of z (see
        :func:`tustin`): the basis of the floating-point responses and of
        the tuner's NLP.
    """

    def __init__(self, impl: Implementation, *, exact: bool = False, delta: bool = False) -> None:
        super().__init__()
        self.impl = impl
        self.delta = delta
        self.T: Any = 1 / Q(impl.sample_hz) if exact else 1.0 / impl.sample_hz
        self.leak: Any = Q(impl.integrator_leak) if exact else impl.integrator_leak
        wf = hz_to_rad(Q(impl.torque_derivative_filter_hz) if exact else impl.torque_derivative_filter_hz)
        sqrt2 = lift(math.sqrt(2.0), wf)
        # s B(s) = wf^2 s / (s^2 + sqrt(2) wf s + wf^2)
        self._dnum, self._dden = tustin([0, wf * wf], [wf * wf, sqrt2 * wf, 1], self.T, delta=delta)

    def filt(self, num: Sequence[Any], den: Sequence[Any]) -> Frac:
        nz, dz = tustin(num, den, self.T, delta=self.delta)
        return Frac(self, nz, {self._factor(("filter", next(self._ids)), dz): 1})

    def integ(self) -> Frac:
        # y_k = a y_{k-1} + T u_k:  T z / (z - a),  or  T (1 + w) / (w + 1 - a)
        if self.delta:
            return Frac(self, [self.T, self.T], {self._factor("integrator", [1 - self.leak, 1]): 1})
        return Frac(self, [0, self.T], {self._factor("integrator", [-self.leak, 1]): 1})

    def deriv(self) -> Frac:
        return Frac(self, self._dnum, {self._factor("derivative", self._dden): 1})


# ------------------------------------------------------------------- paths


@dataclass(frozen=True)
class Paths:
    """The four transfer functions of a law to the motor torque.

    ``tau_m = d tau_d - t tau_k - q q_dot + a theta_ddot`` (measured signals),
    the same signs as the polynomial law (:class:`~sea_tune.model.controllers.ControlLaw`).
    Each is a :class:`Frac`; a path a law does not use is the constant 0.
    """

    d: Frac
    t: Frac
    q: Frac
    a: Frac

    def items(self) -> list[tuple[str, Frac]]:
        return [("d", self.d), ("t", self.t), ("q", self.q), ("a", self.a)]


@dataclass(frozen=True)
class DiscreteLaw:
    """The discrete-time controller at one sample rate, as plain coefficient lists in z.

    Attributes
    ----------
    period_s : float
        Sample period T, s.
    delay_samples : int
        Extra whole samples of delay after the hold.
    paths : dict
        ``{"d": (num, den), "t": ..., "q": ..., "a": ...}``, each path's own
        numerator and denominator, ascending in z (``num(z)/den(z)``), for
        the inputs ``tau_d``, measured torque, motor velocity, output
        acceleration, with the signs of :class:`Paths`.
    den : list
        The common denominator L(z) of the four paths (least common
        multiple of their factors).
    nums : dict
        Each path's numerator over ``den``.
    """

    period_s: Any
    delay_samples: int
    paths: dict[str, tuple[Poly, Poly]]
    den: Poly
    nums: dict[str, Poly]

    @classmethod
    def from_paths(cls, p: Paths, period_s: Any, delay_samples: int) -> DiscreteLaw:
        fr = p.items()
        lcm: dict[Any, int] = {}
        for _, f in fr:
            for k, n in f.den.items():
                lcm[k] = max(lcm.get(k, 0), n)
        ops = p.t.ops
        paths = {name: (list(f.num), f.den_poly()) for name, f in fr}
        nums = {name: ops.scaled(f.num, f.den, lcm) for name, f in fr}
        return cls(period_s, delay_samples, paths, ops.product(lcm), nums)

    @property
    def is_exact(self) -> bool:
        return all(is_exact(c) for c in self.den)
