"""The sampled-data loop: the discrete controller of :mod:`sea_tune.model.implementation` on the continuous plant.

**Frequency responses** are the loop's *fundamental* response: the
steady-state first harmonic of the continuous spring torque under a
sinusoidal excitation below the Nyquist frequency, with the discrete
controller at ``z = exp(jwT)``, the zero-order hold
``G_h = (1 - exp(-jwT))/(jwT)`` and the delay ``z^-n``. The torque feedback
sees the held command through the plant discretised with the zero-order
hold (:mod:`sea_tune.model.zoh`), so the hold's images that the sampled
feedback folds back are in it (:func:`sea_tune.analysis.fractions.loop_fractions` has the formulas).
It is valid below the Nyquist frequency and leaves out aliasing in what a
log at the controller rate sees: the images of the output torque. How it
compares with the simpler fundamental and with simulation is in
``docs/design-notes.md``.

**Stability** is decided exactly on the discrete-time loop: the plant
discretised with the zero-order hold (its matrix exponential computed to 50
digits by mpmath and taken as exact rationals), the controller with exact
rational coefficients, and the delay. The characteristic polynomial is
mapped to the left half-plane by the Cayley transform ``z = (1 + w)/(1 - w)``
and tested by Routh's criterion in exact arithmetic
(:func:`sea_tune.exact.discrete.schur_stable`). The only inexact step is
the 50-digit rounding of ``exp(AT)``.

**Passivity** of Z on ``[0, f_p]`` is proved with ball arithmetic
(:func:`sea_tune.exact.interval.certify_nonnegative`) on the fundamental
response, from the exact rational controller coefficients, expanded as arb
series (:mod:`sea_tune.analysis.series`): no grid decides it.

**Noise** follows the sampling: white noise of standard deviation sigma on
each sample has a flat one-sided PSD ``sigma^2 / f_N`` up to the Nyquist
frequency ``f_N``, so ``rms^2 = (sigma^2 / f_N) int_0^{f_N} |T|^2 df``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError
from ..exact.discrete import schur_stable, spectral_radius
from ..exact.interval import IntervalVerdict, VerdictCache, arb_of, certify_nonnegative
from ..exact.poly import Poly, taylor_shift, trim
from ..exact.rational import Q
from ..model.controllers import Controller, get_controller
from ..model.gains import Gains
from ..model.implementation import DiscreteLaw, Implementation
from ..model.problem import Problem
from ..model.zoh import discrete_char_poly, zoh_plant, zoh_plant_delta
from ..units import TWO_PI
from .bandwidth import proved_bandwidth_hz
from .fractions import loop_fractions
from .loops import FrequencyResponse, Response, as_frequencies_hz
from .margins import Margins, margins_from_loop
from .metrics import bandwidth_numeric, noise_rms_numeric, peak_numeric, resonance_peak_db_numeric
from .search import zoom_first
from .series import ArbPlant, hold, hold_point_series, make_expansion, z_poly_series, z_series_at
from .step import StepMethods, StepSystem
from .step_systems import StepParts, sampled_parts, sampled_system

__all__ = ["Margins", "PROOFS", "SampledLoop", "SampledPassivity", "SampledResponse"]


#: the process's decided proofs (:meth:`SampledLoop.certify_re_z`)
PROOFS = VerdictCache()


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
        n, d = self.loop.fractions(np.asarray(w, float), (self.which,))[self.which]  # this one only
        return n / d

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


class SampledLoop(StepMethods):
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
    figures_found_by: ClassVar[str] = "sampled"

    def __init__(self, controller: Controller | str, problem: Problem, gains: Gains, impl: Implementation | None = None) -> None:
        ctrl = get_controller(controller) if isinstance(controller, str) else controller
        if not isinstance(gains, ctrl.gains_type):
            raise ParameterError(f"{ctrl.name} takes {ctrl.gains_type.__name__}, got {type(gains).__name__}")
        impl = impl if impl is not None else problem.implementation
        if impl is None:
            raise ParameterError("the problem has no [implementation] table: the sampled loop needs sample_hz and the rest")
        self.controller, self.gains, self.problem, self.impl = ctrl, gains, problem, impl
        self.plant = problem.plant
        #: the controller's own model of the plant (its law's), which a model error leaves nominal
        self.law_plant = problem.law_plant
        self.law: DiscreteLaw = ctrl.discrete_law(self.law_plant, gains, impl)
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
        law = self.controller.discrete_law(self.law_plant, self.gains, self.impl, delta=True)
        a, nd, nq = zoh_plant_delta(self.plant, self.period_s)
        polys = {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}
        return {kk: np.asarray([float(c) for c in v][::-1], float) for kk, v in polys.items()}

    def fractions(self, w: np.ndarray, which: Sequence[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Numerators and denominators of H, Z and the noise sensitivities at ``w`` (rad/s); see :func:`~sea_tune.analysis.fractions.loop_fractions`.

        ``which`` names the ones to compute (``"H"``, ``"Z"``, ``"T:<sensor>"``); default all.
        """
        w = np.asarray(w, float)
        th = w * self.period_s
        zm1 = -2 * np.sin(th / 2) ** 2 + 1j * np.sin(th)  # exp(j theta) - 1 without cancellation
        polys = self._delta_polys
        sensors = self.controller.sensors if which is None else [k[2:] for k in which if k.startswith("T:")]
        outs = ("H", "Z") if which is None else [k for k in which if not k.startswith("T:")]
        return loop_fractions(lambda name: np.polyval(polys[name], zm1), 1j * w, hold(th),
                              np.exp(1j * th * self.law.delay_samples), self.plant, sensors, outs)

    def responses(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """H, Z and every sensor's noise sensitivity at ``w`` (rad/s), complex arrays (see :func:`~sea_tune.analysis.fractions.loop_fractions`)."""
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
    def step_system(self) -> StepSystem:
        """The spring torque's step response: the recursion at the samples, the held plant between (:mod:`.step_systems`)."""
        law = self.controller.discrete_law(self.law_plant, self.gains, self.impl, delta=True)
        return sampled_system(law, self.plant, self.dc_values["H"])

    @cached_property
    def step_parts(self) -> StepParts:
        """:attr:`step_system` in exact rationals, for :func:`~sea_tune.analysis.step_proof.prove_step`."""
        return sampled_parts(self.controller.discrete_law(self.law_plant, self.gains, self.impl, exact=True, delta=True), self.plant)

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
        return self.controller.discrete_law(self.law_plant, self.gains, self.impl, exact=True)

    @cached_property
    def _zoh_float(self) -> tuple[Poly, Poly, Poly]:
        return zoh_plant(self.plant, self.period_s, exact=False)

    def characteristic(self, delay_samples: int | None = None) -> Poly:
        """The exact characteristic polynomial of the discrete loop (ascending in z)."""
        law = self._exact_law
        return trim(discrete_char_poly(law, zoh_plant(self.plant, law.period_s, exact=True), Q(self.plant.stiffness), delay_samples))

    @cached_property
    def stable(self) -> bool:
        """Exact Schur stability of the discrete loop (controller modes included)."""
        return schur_stable(self.characteristic())

    def spectral_radius(self, delay_samples: int | None = None) -> float:
        """Largest closed-loop pole magnitude ``|z|`` (below 1: stable; ``1 - radius`` is the stability margin)."""
        return spectral_radius(self.characteristic(delay_samples))

    def stable_with_delay(self, delay_samples: int) -> bool:
        """Exact stability with another whole number of samples of delay."""
        return schur_stable(self.characteristic(delay_samples))

    def characteristic_float(self) -> Poly:
        """The characteristic polynomial in floating point (for poles and quick screens)."""
        return discrete_char_poly(self.law, self._zoh_float, self.plant.stiffness)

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

    def checked_bandwidth_hz(self) -> tuple[float, str]:
        """``(bandwidth, "proved")`` with no crossing below it proved (:mod:`.bandwidth`), else ``(float figure, "sampled")``."""
        if not self.stable:
            return math.nan, "sampled"
        bw, ok = proved_bandwidth_hz(self)
        return bw, "proved" if ok else "sampled"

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
        """Prove ``Re Z >= margin`` on ``band_hz`` (default ``[0, f_p]``) with ball arithmetic; exact stability too.

        Kept per loop and question: a result, its summary and its scenarios ask the same loop for it.
        """
        lo_hz, hi_hz = band_hz if band_hz is not None else (0.0, self.impl.passivity_hz)
        memo = self.__dict__.setdefault("_passivity_memo", {})
        key = (float(lo_hz), float(hi_hz), float(margin), int(budget))
        if key not in memo:
            memo[key] = self._passivity(lo_hz, hi_hz, margin, budget)
        return memo[key]

    def _passivity(self, lo_hz: float, hi_hz: float, margin: float, budget: int) -> SampledPassivity:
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
        """The rigorous part of :meth:`passivity`: ``Re Z >= margin`` on ``[lo_hz, hi_hz]``, in ``theta = w T``.

        A decided verdict depends only on the loop (its plant and exact law) and the band, not on the
        budget, so it is kept (:data:`PROOFS`): the analysis proves an add-on's loop at its alpha once,
        where the alpha search and the summary each asked for it.
        """
        law = self._exact_law  # the key is the loop itself: the plant and the exact law that runs, not its name
        key = (self.plant, law.period_s, law.delay_samples, tuple(law.den), tuple(sorted((k, tuple(v)) for k, v in law.nums.items())),
               float(lo_hz), float(hi_hz), float(margin))
        got = PROOFS.get(key)
        if got is None:
            got = self._certify_re_z(lo_hz, hi_hz, margin, budget)
            if got.ok is not None:
                PROOFS.put(key, got)
        return got

    def _certify_re_z(self, lo_hz: float, hi_hz: float, margin: float, budget: int) -> IntervalVerdict:
        expand = self.expansion("Z", shift=margin)
        scale = TWO_PI * self.period_s

        def values(th: np.ndarray) -> np.ndarray:
            num, den = self.fractions(th / self.period_s, ("Z",))["Z"]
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
        plant = ArbPlant(Q(self.plant.inertia), Q(self.plant.damping), Q(self.plant.stiffness))
        sensors = (which[2:],) if which.startswith("T:") else ()
        outs = () if sensors else (which,)
        return loop_fractions(lambda name: at1(polys[name]), Q(0), Q(1), Q(1), plant, sensors, outs)[which]

    @cached_property
    def _arb_data(self) -> tuple[Any, Any, dict[str, list[Any]]]:
        """The plant, 1/T and every polynomial of the loop (in powers of z - 1) as arb balls, from exact rationals."""
        import flint

        law = self._exact_law
        plant = ArbPlant(*(arb_of(Q(x)) for x in (self.plant.inertia, self.plant.damping, self.plant.stiffness)))
        a, nd, nq = zoh_plant(self.plant, law.period_s, exact=True)
        polys = {kk: [flint.acb(arb_of(c)) for c in taylor_shift(v)]
                 for kk, v in {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}.items()}
        return plant, arb_of(1 / Q(law.period_s)), polys

    def fraction_series(self, c: float, t0: Any, n: int, which: Sequence[str] = ("H", "Z")) -> dict[str, tuple[Any, Any]]:
        """:func:`~sea_tune.analysis.fractions.loop_fractions` at ``theta = c + t0 + t`` as arb series in t (``n`` terms).

        ``t0`` is 0 or a ball ``[-r, r]``. Every polynomial in z is first
        re-centred at ``z_c = exp(jc)``, so that ball arithmetic sees only the
        variation over the interval (``z - z_c = z_c expm1(j (t0 + t))``), not
        the size of each term.
        """
        import flint

        acb = flint.acb
        I = acb(0, 1)
        plant, inv_t, polys = self._arb_data
        zc1, zc, dt, dz, th = z_series_at(c, t0, n)
        delay = self.law.delay_samples
        zn = zc**delay * ((I * delay) * dt).exp()
        sensors = [x[2:] for x in which if x.startswith("T:")]
        outs = [x for x in which if not x.startswith("T:")]

        def ev(name: str) -> Any:
            return z_poly_series(polys[name], zc1, dz, n)

        return loop_fractions(ev, I * th * inv_t, hold_point_series(th, n), zn, plant, sensors, outs)

    def expansion(self, which: str, *, shift: float = 0.0, order: int = 10) -> Any:
        """Taylor expansions, in ``theta = w T``, of a function with the sign of ``Re F - shift``, for the proofs.

        With ``F = N/D`` from :func:`~sea_tune.analysis.fractions.loop_fractions` (``which`` is ``"Z"``,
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


def _ratio(a: Any, b: Any) -> float:
    if b == 0:
        return math.inf if a != 0 else math.nan
    return float(a / b)
