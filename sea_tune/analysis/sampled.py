"""The sampled-data loop: the discrete controller of :mod:`sea_tune.model.implementation` on the continuous plant.

**Frequency responses** are the loop's *fundamental* response: the
steady-state first harmonic of the continuous spring torque under a
sinusoidal excitation below the Nyquist frequency, with the discrete
controller at ``z = exp(jwT)``, the zero-order hold
``G_h = (1 - exp(-jwT))/(jwT)`` and the delay ``z^-n``. The torque feedback
sees the held command through the plant discretised with the zero-order
hold, so the hold's images that the sampled feedback folds back are in it
(:func:`loop_fractions` has the formulas). The simpler fundamental, the
plant at ``jw`` times ``G_h`` in place of that, is off by up to 1.3 % and
1 degree below 100 Hz at 1 kHz for FSFm, whose motor-velocity feedback is
unfiltered (at most 0.16 % and 0.07 degree for the others).

It is valid below the Nyquist frequency and leaves out aliasing in what a
log at the controller rate sees: the images of the output torque. Against
sine identifications from the samples of a linear simulation
(``tests/test_implementation.py``) it agrees within 5e-5 and 1.3e-3 degree
below ``sample_hz / 20`` and 6.5e-4 and 0.01 degree up to ``sample_hz / 10``,
for every controller of the paper.

**Stability** is decided exactly on the discrete-time loop: the plant
discretised with the zero-order hold (its matrix exponential computed to 50
digits by mpmath and taken as exact rationals), the controller with exact
rational coefficients, and the delay. The characteristic polynomial is
mapped to the left half-plane by the Cayley transform ``z = (1 + w)/(1 - w)``
and tested by Routh's criterion in exact arithmetic. The only inexact step is
the 50-digit rounding of ``exp(AT)``.

**Passivity** of Z on ``[0, f_p]`` is proved with ball arithmetic
(:func:`sea_tune.exact.interval.certify_nonnegative`) on the fundamental
response, from the exact rational controller coefficients: no grid decides it.

**Noise** follows the sampling: white noise of standard deviation sigma on
each sample has a flat one-sided PSD ``sigma^2 / f_N`` up to the Nyquist
frequency ``f_N``, so ``rms^2 = (sigma^2 / f_N) int_0^{f_N} |T|^2 df``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError
from ..exact.interval import Expansion, IntervalVerdict, arb_of, certify_nonnegative
from ..exact.passivity import is_hurwitz
from ..exact.poly import Poly, padd, pmul, pscale, pshift, taylor_shift, trim
from ..exact.rational import Q, to_exact
from ..model.controllers import Controller, get_controller
from ..model.gains import Gains
from ..model.implementation import DiscreteLaw, Implementation
from ..model.plant import Plant
from ..model.problem import Problem
from ..units import TWO_PI
from .loops import FrequencyResponse, Response, as_frequencies_hz
from .margins import Margins, margins_from_loop
from .metrics import bandwidth_numeric, noise_rms_numeric, peak_numeric, resonance_peak_db_numeric
from .search import zoom_first

__all__ = ["Margins", "SampledLoop", "SampledPassivity", "SampledPort", "SampledResponse", "schur_stable", "zoh_plant"]

_SMALL_THETA = 1e-4  # below this w T the hold is evaluated from its Taylor series


# --------------------------------------------------------------- the plant


def zoh_plant(plant: Plant, T: Any, *, exact: bool) -> tuple[Poly, Poly, Poly]:
    return _zoh_cached(float(plant.inertia), float(plant.damping), float(plant.stiffness), T if exact else float(T), exact)


@lru_cache(maxsize=256)
def _zoh_cached(j0: float, b0: float, k0: float, T: Any, exact: bool) -> tuple[Poly, Poly, Poly]:
    """The plant discretised with the zero-order hold, from the held motor torque to the samples.

    With the output locked, the state ``(q - theta, q_dot)`` obeys
    ``x' = A x + B tau_m``; over one period ``x_{k+1} = Phi x_k + Gamma u_k``
    with ``Phi = exp(A T)`` (mpmath, 50 digits) and
    ``Gamma = int_0^T exp(A t) dt B = A^-1 (Phi - I) B``, computed from the
    rounded ``Phi`` so that the hold's DC identities are exact.

    Returns
    -------
    A, N_delta, N_qdot : list
        Ascending coefficients in z of ``det(zI - Phi)`` and of the numerators
        of the spring deflection ``q - theta`` (so ``tau_k = k N_delta / A``)
        and of the motor velocity. Exact rationals with ``exact=True``,
        else floats. Cached: the plant is the same for every gain tried.
    """
    import mpmath

    with mpmath.workdps(50):
        j, b, k = (mpmath.mpf(x) for x in (j0, b0, k0))
        t = mpmath.mpf(T.numerator) / mpmath.mpf(T.denominator) if hasattr(T, "numerator") else mpmath.mpf(float(T))
        e = mpmath.expm(mpmath.matrix([[0, 1], [-k / j, -b / j]]) * t)
        p11, p12, p21, p22 = (_mpf_to_q(e[i, jj]) for i, jj in ((0, 0), (0, 1), (1, 0), (1, 1)))
    # Gamma = A^-1 (Phi - I) B, computed exactly from the rounded Phi, so that the hold's structural
    # identities are exact: the DC gain k Nd(1) = A(1), and Nq(1) = 0 (A^-1 B = [-1/k, 0])
    kk = Q(k0)
    g1 = -((p11 - 1) / kk)  # (Phi - I) [-1/k, 0]^T  (B = [0, 1/j])
    g2 = -(p21 / kk)
    a = [p11 * p22 - p12 * p21, -(p11 + p22), Q(1)]
    n_delta = [-p22 * g1 + p12 * g2, g1]  # [1, 0] adj(zI - Phi) Gamma
    n_qdot = [p21 * g1 - p11 * g2, g2]  # [0, 1] adj(zI - Phi) Gamma
    if not exact:
        a, n_delta, n_qdot = ([float(c) for c in v] for v in (a, n_delta, n_qdot))
    return a, n_delta, n_qdot


@lru_cache(maxsize=256)
def _zoh_delta_cached(j0: float, b0: float, k0: float, T: float) -> tuple[Poly, Poly, Poly]:
    exact = _zoh_cached(j0, b0, k0, T, True)
    return tuple([float(c) for c in taylor_shift(v)] for v in exact)  # type: ignore[return-value]


def zoh_plant_delta(plant: Plant, T: float) -> tuple[Poly, Poly, Poly]:
    """:func:`zoh_plant` in powers of ``w = z - 1``, shifted exactly and then rounded (floats).

    The plant's poles sit near ``z = 1``; its coefficients in z cancel there,
    these do not.
    """
    return _zoh_delta_cached(float(plant.inertia), float(plant.damping), float(plant.stiffness), float(T))


def delta_power(n: int) -> Poly:
    """``z^n = (1 + w)^n`` in powers of ``w = z - 1``."""
    out: Poly = [1]
    for _ in range(n):
        out = pmul(out, [1, 1])
    return out


def cayley_delta(p: Sequence[Any]) -> Poly:
    """:func:`cayley` of a polynomial given in ``w = z - 1``: ``(1 - v)^N p(2v / (1 - v))``."""
    n = len(p) - 1
    out: Poly = [0] * (n + 1)
    pw_v, pw_m = [[1]], [[1]]
    for _ in range(n):
        pw_v.append(pmul(pw_v[-1], [0, 2]))
        pw_m.append(pmul(pw_m[-1], [1, -1]))
    for i, c in enumerate(p):
        out = padd(out, pscale(pmul(pw_v[i], pw_m[n - i]), c))
    return out


def _mpf_to_q(x: Any) -> Any:
    """An mpmath number as the exact rational of its binary value."""
    import mpmath

    sign, man, exp, _ = mpmath.mpf(x)._mpf_  # man_exp would drop the sign
    q = Q(int(man)) * (Q(2) ** exp if exp >= 0 else 1 / Q(2) ** (-exp))
    return -q if sign else q


def cayley(p: Sequence[Any]) -> Poly:
    """``(1 - w)^N p((1 + w)/(1 - w))``: Schur polynomials in z map to Hurwitz polynomials in w."""
    n = len(p) - 1
    out: Poly = [0] * (n + 1)
    one_p, one_m = [1, 1], [1, -1]
    pw_p, pw_m = [[1]], [[1]]
    for _ in range(n):
        pw_p.append(pmul(pw_p[-1], one_p))
        pw_m.append(pmul(pw_m[-1], one_m))
    for i, c in enumerate(p):
        out = padd(out, pscale(pmul(pw_p[i], pw_m[n - i]), c))
    return out


def schur_stable(p: Sequence[Any]) -> bool:
    """Exact test that every root of ``p`` (ascending, in z) lies strictly inside the unit circle."""
    q = trim(to_exact(p))
    if len(q) == 1:
        return q[0] != 0
    if sum(c * (-1) ** i for i, c in enumerate(q)) == 0:  # a root at z = -1: the Cayley map loses a degree
        return False
    return is_hurwitz(cayley(q))


# -------------------------------------------------------------- responses


@dataclass(frozen=True)
class SampledResponse:
    """One transfer function of the sampled loop (fundamental response); callable at w in rad/s.

    Valid below the Nyquist frequency ``valid_below_hz``.
    """

    loop: SampledLoop
    which: str
    valid_below_hz: float

    def __call__(self, w: Any) -> np.ndarray:
        return self.loop.responses(np.asarray(w, float))[self.which]

    def mag(self, w: Any) -> np.ndarray:
        """``|G(jw)|`` at ``w`` rad/s."""
        return np.abs(self(w))

    @property
    def dc_gain(self) -> float:
        """The exact DC value as a float (``inf`` for a pole at DC)."""
        return self.loop.dc_values[self.which]

    def tf(self) -> Any:
        raise ParameterError(
            "the implementation model's loop is not a rational transfer function in s "
            "(it mixes s with exp(sT)); use its response at given frequencies, or --ideal / ideal=True for tf()"
        )


# ------------------------------------------------------- the loop's responses

_PATH_OF = {"torque": "t", "motor_velocity": "q", "output_acceleration": "a"}


def loop_fractions(ev: Any, s: Any, hold: Any, z_n: Any, plant: Any, sensors: Sequence[str],
                   which: Sequence[str] = ("H", "Z")) -> dict[str, tuple[Any, Any]]:
    """H, Z and the noise sensitivities of the sampled-data loop as (numerator, denominator) pairs.

    The formulas, written once and generic in the number type: numpy complex
    arrays for the float responses, arb series for the proofs, CasADi pairs
    in the tuner. Numerators and denominators are *entire* functions of
    ``theta = w T`` (polynomials in z and s, the hold, exponentials): no
    division, so nothing cancels near the plant's lightly damped poles.

    Parameters
    ----------
    ev : callable
        ``ev(name)``: the polynomial ``name`` at ``z = exp(jwT)``, for the
        controller's common denominator ``"L"`` and numerators ``"d", "t",
        "q", "a"``, and the zero-order-hold plant's ``"A"`` (``det(zI - Phi)``),
        ``"Nd"`` (deflection) and ``"Nq"`` (motor velocity).
    s : the Laplace variable ``jw``
    hold : the zero-order hold ``(1 - exp(-jwT))/(jwT)``
    z_n : ``z^n`` for the delay
    plant : object with ``inertia, damping, stiffness`` in the number type
    sensors : sensors fed back, for the ``"T:<sensor>"`` keys
    which : which of ``"H"`` and ``"Z"`` to compute

    Notes
    -----
    The held motor torque's fundamental is ``hold * U``, with ``U`` the
    discrete command, which the exact discrete loop fixes (the plant
    discretised with the zero-order hold, ``G_tau = k Nd / A``,
    ``G_q = Nq / A``). With the characteristic polynomial
    ``char = z^n A L + k Nd c_t + Nq c_q`` and ``P = j s^2 + b s + k``::

        H   = k hold c_d A / (P char)
        Z   = k [P (j s + b) char - hold A (k (j s + b) c_t - k c_q + s P c_a)] / (P^2 char)
        T_n = k hold c_n A / (P char)

    This is the exact steady-state fundamental of the continuous spring torque
    under sinusoidal excitation: the images the hold makes are sampled again
    and fold back through ``G``, which the simpler fundamental approximation
    (``G`` replaced by its own fundamental, the plant at ``jw`` times the hold)
    leaves out.
    """
    j, b, k = plant.inertia, plant.damping, plant.stiffness
    L, A = ev("L"), ev("A")
    ct, cq, ca = ev("t"), ev("q"), ev("a")
    char = z_n * A * L + k * ev("Nd") * ct + ev("Nq") * cq
    p = (j * s + b) * s + k
    hA = hold * A
    pc = p * char
    out: dict[str, tuple[Any, Any]] = {}
    if "H" in which:
        out["H"] = (k * hA * ev("d"), pc)
    if "Z" in which:
        js_b = j * s + b
        out["Z"] = (k * (p * js_b * char - hA * (k * js_b * ct - k * cq + s * p * ca)), p * pc)
    for sensor in sensors:
        out[f"T:{sensor}"] = (k * hA * ev(_PATH_OF[sensor]), pc)
    return out


def loop_responses(ev: Any, s: Any, hold: Any, z_n: Any, plant: Any, sensors: Sequence[str],
                   which: Sequence[str] = ("H", "Z")) -> dict[str, Any]:
    """:func:`loop_fractions` divided out: the responses themselves."""
    return {key: n / d for key, (n, d) in loop_fractions(ev, s, hold, z_n, plant, sensors, which).items()}


# -------------------------------------------------------------------- loop


@dataclass(frozen=True)
class SampledPassivity:
    """Rigorous passivity verdict of the sampled loop's Z on ``[0, band_hz]``.

    Attributes
    ----------
    passive : bool
        Stable (exact) and ``Re Z >= 0`` on the band (proved).
    stable : bool
    band_hz : (float, float)
    min_re_z : float
        Smallest ``Re Z`` on the band (float estimate; 0 or more when passive), N m s/rad.
    min_re_z_hz : float
    first_nonpassive_hz : float or None
        First frequency above the band, below Nyquist, where ``Re Z < 0``.
    decided : bool
        False when the proof ran out of budget (then ``passive`` is False).
    reason : str
    """

    passive: bool
    stable: bool
    band_hz: tuple[float, float]
    min_re_z: float
    min_re_z_hz: float
    first_nonpassive_hz: float | None
    decided: bool
    reason: str


class SampledLoop:
    """A controller's sampled-data loop on a problem's plant, at the problem's implementation.

    A :class:`~sea_tune.analysis.loops.Loop`: its responses hold below the
    Nyquist frequency ``valid_below_hz``, where its metrics search dense grids
    (the responses are not rational in s); stability is exact (Schur), and
    passivity proved on the band with ball arithmetic.

    Parameters
    ----------
    controller : Controller or str
    problem : Problem
    gains : Gains
    impl : Implementation, optional
        Default: ``problem.implementation``.
    """

    model: ClassVar[str] = "implementation"

    def __init__(self, controller: Controller | str, problem: Problem, gains: Gains, impl: Implementation | None = None) -> None:
        ctrl = get_controller(controller) if isinstance(controller, str) else controller
        if not isinstance(gains, ctrl.gains_type):
            raise ParameterError(f"{ctrl.name} takes {ctrl.gains_type.__name__}, got {type(gains).__name__}")
        impl = impl if impl is not None else problem.implementation
        if impl is None:
            raise ParameterError("the problem has no [implementation] table: the sampled loop needs sample_hz and the rest")
        self.controller, self.gains, self.problem, self.impl = ctrl, gains, problem, impl
        self.plant = problem.plant
        self.law: DiscreteLaw = ctrl.discrete_law(self.plant, gains, impl)
        self.period_s = impl.period_s
        self.valid_below_hz = impl.nyquist_hz
        self.H = SampledResponse(self, "H", self.valid_below_hz)
        self.Z = SampledResponse(self, "Z", self.valid_below_hz)
        #: the noise sensitivities by sensor, as ClosedLoop.T
        self.T = {s: SampledResponse(self, f"T:{s}", self.valid_below_hz) for s in ctrl.sensors}

    def tf(self, which: str) -> Any:
        """As :meth:`ClosedLoop.tf <sea_tune.analysis.loops.ClosedLoop.tf>`; always raises: the loop is not rational in s.

        Raises
        ------
        ParameterError
            Naming the way out (the response at given frequencies, or ``ideal=True``).
        """
        valid = ["H", "Z"] + [f"T_{s}" for s in self.T]
        if which not in valid:
            raise ParameterError(f"unknown transfer function {which!r}; valid are {valid}")
        return self.Z.tf()

    # ---------------------------------------------------------- responses

    @cached_property
    def _delta_polys(self) -> dict[str, np.ndarray]:
        """Every polynomial of the loop in powers of ``z - 1`` (descending, for polyval), built in that basis."""
        law = self.controller.discrete_law(self.plant, self.gains, self.impl, delta=True)
        a, nd, nq = zoh_plant_delta(self.plant, self.period_s)
        polys = {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}
        return {kk: np.asarray([float(c) for c in v][::-1], float) for kk, v in polys.items()}

    def fractions(self, w: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Numerators and denominators of H, Z and the noise sensitivities at ``w`` (rad/s); see :func:`loop_fractions`."""
        w = np.asarray(w, float)
        th = w * self.period_s
        zm1 = -2 * np.sin(th / 2) ** 2 + 1j * np.sin(th)  # exp(j theta) - 1 without cancellation
        polys = self._delta_polys
        return loop_fractions(lambda name: np.polyval(polys[name], zm1), 1j * w, _hold(th),
                              np.exp(1j * th * self.law.delay_samples), self.plant, self.controller.sensors)

    def responses(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """H, Z and every sensor's noise sensitivity at ``w`` (rad/s), complex arrays (see :func:`loop_fractions`)."""
        return {key: n / d for key, (n, d) in self.fractions(w).items()}

    def loop_gain(self, w: np.ndarray) -> np.ndarray:
        """The exact discrete loop gain broken at the motor torque, ``z^-n (C_t G_tau + C_q G_qdot)``, at ``z = exp(jwT)``."""
        z = np.exp(1j * np.asarray(w, float) * self.period_s)
        ev = lambda p: np.polyval(np.asarray([complex(x) for x in p[::-1]]), z)  # noqa: E731
        a, nd, nq = self._zoh_float
        k = self.plant.stiffness
        law = self.law
        return z ** (-law.delay_samples) * (k * ev(nd) * ev(law.nums["t"]) + ev(nq) * ev(law.nums["q"])) / (ev(a) * ev(law.den))

    @cached_property
    def dc_values(self) -> dict[str, float]:
        """H(0), Z(0) and T(0), exact (z = 1, s = 0, hold 1) and then rounded."""
        law = self._exact_law
        at1 = lambda p: sum(p, Q(0))  # noqa: E731  p(1)
        L, c = at1(law.den), {kk: at1(v) for kk, v in law.nums.items()}
        k, b = Q(self.plant.stiffness), Q(self.plant.damping)
        dd = k * L + k * c["t"]
        out = {"H": _ratio(k * c["d"], dd), "Z": _ratio(k * (b * L + c["q"]), dd)}
        key = {"torque": "t", "motor_velocity": "q", "output_acceleration": "a"}
        for sensor in self.controller.sensors:
            out[f"T:{sensor}"] = _ratio(k * c[key[sensor]], dd)
        return out

    # ----------------------------------------------------------- exact parts

    @cached_property
    def _exact_law(self) -> DiscreteLaw:
        return self.controller.discrete_law(self.plant, self.gains, self.impl, exact=True)

    @cached_property
    def _zoh_float(self) -> tuple[Poly, Poly, Poly]:
        return zoh_plant(self.plant, self.period_s, exact=False)

    def characteristic(self, delay_samples: int | None = None) -> Poly:
        """The exact characteristic polynomial of the discrete loop (ascending in z)."""
        law = self._exact_law
        n = law.delay_samples if delay_samples is None else delay_samples
        a, nd, nq = zoh_plant(self.plant, law.period_s, exact=True)
        k = Q(self.plant.stiffness)
        return trim(padd(pshift(pmul(a, law.den), n), padd(pscale(pmul(nd, law.nums["t"]), k), pmul(nq, law.nums["q"]))))

    @cached_property
    def stable(self) -> bool:
        """Exact Schur stability of the discrete loop (controller modes included)."""
        return schur_stable(self.characteristic())

    def stable_with_delay(self, delay_samples: int) -> bool:
        """Exact stability with another whole number of samples of delay."""
        return schur_stable(self.characteristic(delay_samples))

    def characteristic_float(self) -> Poly:
        """The characteristic polynomial in floating point (for poles and quick screens)."""
        law = self.law
        a, nd, nq = self._zoh_float
        k = self.plant.stiffness
        return padd(pshift(pmul(a, law.den), law.delay_samples), padd(pscale(pmul(nd, law.nums["t"]), k), pmul(nq, law.nums["q"])))

    def poles(self) -> np.ndarray:
        """Closed-loop poles as continuous-equivalent rates ``log(z)/T``, rad/s (floating point)."""
        p = [float(c) for c in self.characteristic_float()]
        zs = np.roots(p[::-1]) if len(p) > 1 else np.empty(0)
        zs = zs[np.abs(zs) > 0]
        return np.log(zs.astype(complex)) / self.period_s

    # --------------------------------------------------------------- margins

    def margins(self) -> Margins:
        """Delay, gain and phase margins of the exact discrete loop (see :class:`Margins`).

        An extra delay ``tau`` multiplies the loop gain by ``exp(-jw tau)``;
        this is exact for whole samples and an interpolation between them.
        """
        f = np.concatenate([np.logspace(-3, math.log10(self.valid_below_hz), 6000)[:-1], [self.valid_below_hz * (1 - 1e-9)]])
        w = TWO_PI * f
        return margins_from_loop(w, self.loop_gain(w), self.stable)

    # --------------------------------------------------------------- metrics

    def bandwidth_hz(self) -> float:
        """-3 dB bandwidth of H below Nyquist, Hz (grid, then zoomed grids); nan if the loop is unstable."""
        return bandwidth_numeric(self.H, self.valid_below_hz) / TWO_PI if self.stable else math.nan

    def peak_db(self) -> float:
        """Resonance peak of H below Nyquist, dB; nan if the loop is unstable."""
        return resonance_peak_db_numeric(self.H, self.valid_below_hz) if self.stable else math.nan

    def peak_gain(self, response: Response) -> tuple[float, float]:
        """Maximum of ``|response(jw)|`` on ``[0, Nyquist)`` and where, rad/s (grid, then zoomed grids)."""
        return peak_numeric(response, self.valid_below_hz)

    def noise_rms(self, band_hz: tuple[float, float], sigmas: Mapping[str, float]) -> dict[str, float]:
        """Each sensor's RMS noise torque, N m, from white noise of std ``sigmas[sensor]`` flat over ``band_hz`` (Hz).

        By doubling composite Gauss-Legendre (:func:`~sea_tune.analysis.metrics.noise_rms_numeric`).
        """
        return {s: noise_rms_numeric(t, sigmas[s], band_hz) for s, t in self.T.items()}

    def log_grid_hz(self, n: int = 500) -> np.ndarray:
        """``n`` log-spaced frequencies, Hz, from 0.01 Hz to just under the Nyquist frequency."""
        return np.logspace(-2, math.log10(self.valid_below_hz * (1 - 1e-9)), n)

    def response(self, f_hz: Any = None) -> FrequencyResponse:
        """H, Z and every T at ``f_hz`` (Hz, below Nyquist; default :meth:`log_grid_hz`), in one evaluation."""
        f = self.log_grid_hz() if f_hz is None else as_frequencies_hz(f_hz)
        v = self.responses(TWO_PI * f)
        return FrequencyResponse(f, v["H"], v["Z"], {s: v[f"T:{s}"] for s in self.T},
                                 name=self.controller.name, model=self.model)

    # ------------------------------------------------------------- passivity

    def passivity(self, band_hz: tuple[float, float] | None = None, margin: float = 0.0, budget: int = 20000) -> SampledPassivity:
        """Prove ``Re Z >= margin`` on ``band_hz`` (default ``[0, f_p]``) with ball arithmetic; exact stability too."""
        lo_hz, hi_hz = band_hz if band_hz is not None else (0.0, self.impl.passivity_hz)
        verdict = self.certify_re_z(lo_hz, hi_hz, margin, budget)
        first = self.first_nonpassive_hz(hi_hz)
        stable = self.stable
        mn, at = self.min_re_z(lo_hz, hi_hz)  # for the report; the verdict above is the proof
        if verdict.ok:
            mn = max(mn, margin)
        band = (lo_hz, hi_hz)
        if not stable:
            reason = "not passive: the sampled loop is unstable (exact discrete-time test)"
        elif verdict.ok is None:
            reason = f"not certified: Re Z is too close to {margin:g} near {at:.4g} Hz to prove it within the budget"
        elif not verdict.ok:
            reason = f"not passive: Re Z < {margin:g} at {verdict.witness / (TWO_PI * self.period_s):.4g} Hz (proved), within {lo_hz:g}-{hi_hz:g} Hz; min {mn:.4g} N m s/rad at {at:.4g} Hz"
        else:
            reason = f"passive on {lo_hz:g}-{hi_hz:g} Hz (sampled loop, proved), min Re Z {mn:.4g} N m s/rad at {at:.4g} Hz"
        return SampledPassivity(bool(stable and verdict.ok), stable, band, float(mn), float(at), first, verdict.ok is not None, reason)

    def certify_re_z(self, lo_hz: float, hi_hz: float, margin: float = 0.0, budget: int = 4000) -> IntervalVerdict:
        """The rigorous part of :meth:`passivity`: ``Re Z >= margin`` on ``[lo_hz, hi_hz]``, in ``theta = w T``."""
        expand = self.expansion("Z", shift=margin)
        scale = TWO_PI * self.period_s

        def values(th: np.ndarray) -> np.ndarray:
            num, den = self.fractions(th / self.period_s)["Z"]
            return (num * np.conj(den)).real - margin * np.abs(den) ** 2

        lo, hi = lo_hz * scale, hi_hz * scale
        at_zero = None
        if lo == 0.0:  # N, D real at DC: Re(N conj D) - m |D|^2 = (N - m D) D
            n0, d0 = self._exact_fractions_at_dc("Z")
            at_zero = (n0 - Q(margin) * d0) * d0
        return certify_nonnegative(expand, values, lo, hi, value_at_lo=at_zero, even_at_lo=lo == 0.0, budget=budget)

    def min_re_z(self, lo_hz: float, hi_hz: float) -> tuple[float, float]:
        """Smallest Re Z on the band and where (Hz): a dense grid, then two zoomed grids (float, vectorised)."""
        f = np.unique(np.concatenate([np.linspace(lo_hz, hi_hz, 1201), lo_hz + (hi_hz - lo_hz) * np.logspace(-5, 0, 200)]))
        for _ in range(3):
            re = self.Z(TWO_PI * f).real
            # the lowest frequency within rounding of the minimum: a flat Re Z at DC is "at 0 Hz", not where the noise dips
            i = int(np.flatnonzero(re <= re.min() + 1e-12 * abs(re.min()))[0])
            best = (float(re[i]), float(f[i]))
            a, b = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
            f = np.linspace(a, b, 201)
        return best

    def first_nonpassive_hz(self, above_hz: float) -> float | None:
        """First frequency in ``(above_hz, Nyquist)`` where ``Re Z < 0`` (dense grid, then zoomed grids); None if none."""
        f = np.linspace(above_hz, self.valid_below_hz, 4001)[1:-1]
        re = self.Z(TWO_PI * f).real
        neg = np.nonzero(re < 0)[0]
        if neg.size == 0:
            return None
        i = int(neg[0])
        _, b = zoom_first(lambda x: self.Z(TWO_PI * x).real < 0, (f[i - 1] if i > 0 else above_hz), f[i], rtol=1e-15)
        return b

    def _exact_fractions_at_dc(self, which: str) -> tuple[Any, Any]:
        """Numerator and denominator of ``which`` at DC, exact rationals (z = 1, s = 0, hold 1)."""
        law = self._exact_law
        a, nd, nq = zoh_plant(self.plant, law.period_s, exact=True)
        at1 = lambda p: sum(p, Q(0))  # noqa: E731
        polys = {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}
        plant = _ArbPlant(Q(self.plant.inertia), Q(self.plant.damping), Q(self.plant.stiffness))
        sensors = (which[2:],) if which.startswith("T:") else ()
        outs = () if sensors else (which,)
        return loop_fractions(lambda name: at1(polys[name]), Q(0), Q(1), Q(1), plant, sensors, outs)[which]

    def _exact_dc(self, which: str) -> Any:
        law = self._exact_law
        at1 = lambda p: sum(p, Q(0))  # noqa: E731
        L, c = at1(law.den), {kk: at1(v) for kk, v in law.nums.items()}
        k, b = Q(self.plant.stiffness), Q(self.plant.damping)
        if which == "Z":
            return k * (b * L + c["q"]) / (k * L + k * c["t"])
        raise ValueError(which)

    @cached_property
    def _arb_data(self) -> tuple[Any, Any, dict[str, list[Any]]]:
        """The plant, 1/T and every polynomial of the loop (in powers of z - 1) as arb balls, from exact rationals."""
        import flint

        law = self._exact_law
        plant = _ArbPlant(*(arb_of(Q(x)) for x in (self.plant.inertia, self.plant.damping, self.plant.stiffness)))
        a, nd, nq = zoh_plant(self.plant, law.period_s, exact=True)
        polys = {kk: [flint.acb(arb_of(c)) for c in taylor_shift(v)]
                 for kk, v in {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}.items()}
        return plant, arb_of(1 / Q(law.period_s)), polys

    def fraction_series(self, c: float, t0: Any, n: int, which: Sequence[str] = ("H", "Z")) -> dict[str, tuple[Any, Any]]:
        """:func:`loop_fractions` at ``theta = c + t0 + t`` as arb series in t (``n`` terms).

        ``t0`` is 0 or a ball ``[-r, r]``. Every polynomial in z is first
        re-centred at ``z_c = exp(jc)``, so that ball arithmetic sees only the
        variation over the interval (``z - z_c = z_c expm1(j (t0 + t))``), not
        the size of each term.
        """
        import flint

        acb = flint.acb
        I = acb(0, 1)
        plant, inv_t, polys = self._arb_data
        zc1, zc, dt, dz, th = _z_series_at(c, t0, n)
        delay = self.law.delay_samples
        zn = zc**delay * ((I * delay) * dt).exp()
        sensors = [x[2:] for x in which if x.startswith("T:")]
        outs = [x for x in which if not x.startswith("T:")]

        def ev(name: str) -> Any:
            return _z_poly_series(polys[name], zc1, dz, n)

        return loop_fractions(ev, I * th * inv_t, _hold_point_series(th, n), zn, plant, sensors, outs)

    def expansion(self, which: str, *, shift: float = 0.0, order: int = 10) -> Any:
        """Taylor expansions, in ``theta = w T``, of a function with the sign of ``Re F - shift``, for the proofs.

        With ``F = N/D`` from :func:`loop_fractions` (``which`` is ``"Z"``,
        ``"H"`` or ``"T:<sensor>"``) the function is ``Re(N conj D) - shift |D|^2``:
        ``|D|^2 > 0`` on the real axis, and N and D are entire, so the
        expansions stay tight where F's own formula would divide by nearly
        cancelling factors. See :func:`make_expansion`.
        """
        sh = arb_of(shift)

        def combine(frs: Sequence[dict[str, tuple[Any, Any]]], conj: Any) -> Any:
            num, den = frs[0][which]
            return (num - sh * den) * conj(den)

        return make_expansion([self], [(which,)], combine, order=order)


def _z_series_at(c: float, t0: Any, n: int) -> tuple[Any, Any, Any, Any, Any]:
    """At ``theta = c + t0 + t``: ``z_c - 1``, ``z_c = exp(jc)``, ``t0 + t``, ``z - z_c`` and theta, as arb series in t."""
    import flint

    acb = flint.acb
    zc1 = acb(0, c).expm1()
    zc = zc1 + 1
    dt = flint.acb_series([acb(t0), 1], prec=n)
    dz = zc * _expm1_series(acb(0, 1) * dt, n)
    return zc1, zc, dt, dz, dt + c


def _z_poly_series(p_delta: Sequence[Any], zc1: Any, dz: Any, n: int) -> Any:
    """A polynomial given in powers of ``z - 1`` (acb), at ``z = z_c + dz``: re-centred at ``z_c``, then Horner."""
    import flint

    p = _shifted(p_delta, zc1)
    acc = flint.acb_series([p[-1]], prec=n)
    for cc in p[-2::-1]:
        acc = acc * dz + cc
    return acc


def _shifted(p: Sequence[Any], d: Any) -> list[Any]:
    """Coefficients of ``p(w + d)`` in powers of w, in ball arithmetic."""
    q = list(p)
    for i in range(len(q) - 1):
        for k in range(len(q) - 2, i - 1, -1):
            q[k] = q[k] + d * q[k + 1]
    return q


def make_expansion(loops: Sequence[SampledLoop], keys: Sequence[Sequence[str]], combine: Any, *, order: int = 10) -> Any:
    """``expand(c, a, b)`` for :func:`sea_tune.exact.interval.certify_nonnegative`, of a function of several loops.

    ``combine(fractions, conj)`` gets, for each loop, the dict of
    :meth:`SampledLoop.fraction_series` (the ``keys`` asked for that loop) and
    a conjugation for series in real t; it returns a series whose real part
    is the function to certify. The expansion's coefficients are at the point
    ``c``; its remainder bound is the next coefficient over ``[a, b]``.
    """

    def value(c: float, t0: Any, n: int) -> Any:
        return combine([lp.fraction_series(c, t0, n, k) for lp, k in zip(loops, keys)], _conj_series)

    return series_expansion(value, order=order)


def _conj_series(f: Any) -> Any:
    """The conjugate of an arb series in a real variable: conjugated coefficients."""
    import flint

    return flint.acb_series([x.conjugate() for x in f.coeffs()], prec=f.prec)


def series_expansion(value: Any, *, order: int = 10) -> Any:
    """``expand(c, a, b)`` for :func:`sea_tune.exact.interval.certify_nonnegative` from a series evaluator.

    ``value(c, t0, n)`` returns ``F(c + t0 + t)`` as an arb series in t with
    ``n`` terms, ``t0`` being 0 or a ball ``[-r, r]``. The expansion's
    coefficients are those at the point ``c``; its remainder bound is the
    next coefficient over ``[a, b]``.
    """
    import flint

    acb = flint.acb

    def coeffs(f: Any, n: int) -> list[Any]:
        if f.prec < n:  # a series shorter than asked for would silently drop terms: refuse it
            raise ValueError(f"internal: power series truncated to {f.prec} < {n} terms")
        cs = list(f.coeffs())  # trailing coefficients that are exactly zero are not listed
        return cs + [acb(0)] * (n - len(cs))

    def expand(c: float, a: float, b: float) -> Expansion:
        with _series_cap(order + 2):
            cs = coeffs(value(c, flint.arb(0), order + 1), order + 1)
            tail = None
            if b > a:  # the next coefficient over [a, b], centred at its midpoint
                m, r = 0.5 * (a + b), 0.5 * (b - a)
                nxt = coeffs(value(m, flint.arb(0, r), order + 2), order + 2)[order + 1]
                tail = abs(nxt) if nxt.is_finite() else None
        return Expansion(cs, tail)

    return expand


# ------------------------------------------------- a port without a loop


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
        return self._parts(lambda i, p: ev(p, 1j * w), lambda i, p: ev(z_delta[i], zm1), _hold(th),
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
            zc1, zc, dt, dz, th = _z_series_at(c, t0, n)
            s = acb(0, 1) * th * inv_t

            def horner(i: int, _: Any) -> Any:
                p = s_polys[i]
                acc = flint.acb_series([p[-1]], prec=n)
                for cc in p[-2::-1]:
                    acc = acc * s + cc
                return acc

            delay = zc ** (-n_del) * (acb(0, -n_del) * dt).exp()
            num, den = self._parts(horner, lambda i, _: _z_poly_series(z_polys[i], zc1, dz, n), _hold_point_series(th, n), delay)
            return (num - sh * den) * _conj_series(den)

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


@dataclass(frozen=True)
class _ArbPlant:
    inertia: Any
    damping: Any
    stiffness: Any


def _hold(th: np.ndarray) -> np.ndarray:
    """``(1 - exp(-j theta))/(j theta)``, the zero-order hold at ``theta = w T`` (1 at DC)."""
    th = np.asarray(th, float)
    small = np.abs(th) < _SMALL_THETA
    safe = np.where(small, 1.0, th)
    exact = (1 - np.exp(-1j * safe)) / (1j * safe)
    series = 1 - 1j * th / 2 - th * th / 6 + 1j * th**3 / 24
    return np.where(small, series, exact)


@contextmanager
def _series_cap(n: int) -> Iterator[None]:
    """python-flint truncates power series to ``ctx.cap`` terms (10 by default): raise it for the duration."""
    import flint

    old = flint.ctx.cap
    flint.ctx.cap = max(old, n)
    try:
        yield
    finally:
        flint.ctx.cap = old


def _expm1_series(x: Any, n: int) -> Any:
    """Jets of ``exp(x) - 1``, the constant term from arb's expm1 (no cancellation near 0)."""
    import flint

    cs = list(x.exp().coeffs())
    cs += [flint.acb(0)] * (n - len(cs))
    xc = x.coeffs()  # empty for the zero series
    return flint.acb_series([(xc[0] if xc else flint.acb(0)).expm1(), *cs[1:n]], prec=n)


def _hold_point_series(th: Any, n: int) -> Any:
    """Taylor coefficients of the hold ``(1 - exp(-j theta))/(j theta)`` for a series ``th = c + t``.

    Away from 0 by division; where the (ball) centre ``c`` may be 0, from the
    power series of the hold in ``th`` with a tail bound, so there is no
    removable singularity to divide through.
    """
    import flint

    acb = flint.acb
    I = acb(0, 1)
    c0 = th.coeffs()[0] if th.coeffs() else acb(0)
    if not c0.contains(0):
        return -_expm1_series(-I * th, n) / (I * th)
    if c0 == 0:  # at theta = 0 exactly the coefficients are (-j)^k / (k + 1)!
        return flint.acb_series([(-I) ** k / math.factorial(k + 1) for k in range(n)], prec=n)
    # |c| <= rad <= 1: every Taylor coefficient of order k < n of the tail beyond degree M is at most
    # sum_{m > M} C(m, k) rad^(m - k) / (m + 1)! <= sum_{m > M} 2^m / (m + 1)!  (C(m, k) <= 2^m)
    rad = float(abs(c0).upper())
    if rad > 1:  # pragma: no cover - a ball holding 0 is near 0
        raise ValueError("hold series: ball too wide")
    M = 60
    acc = flint.acb_series([acb(1) / math.factorial(M + 1)], prec=n)
    for mm in range(M - 1, -1, -1):
        acc = acc * (-I * th) + acb(1) / math.factorial(mm + 1)
    tail = flint.arb(0, 2 * 2.0 ** (M + 1) / math.factorial(M + 2))
    return acc + flint.acb_series([acb(tail, tail)] * n, prec=n)


def _ratio(a: Any, b: Any) -> float:
    if b == 0:
        return math.inf if a != 0 else math.nan
    return float(a / b)
