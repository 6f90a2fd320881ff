"""Closed-loop analysis: bandwidth, resonance, poles, noise, impedance, passivity.

:func:`analyze` is the API behind ``sea-tune analyze``; it returns one
:class:`ControllerReport` per controller, and :meth:`ControllerReport.to_dict`
is exactly what ``--json`` prints.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import control
import numpy as np
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq

from .controllers import CONTROLLERS, PAPER_CONTROLLERS, ClosedLoopPolys, Controller, Gains, get_controller
from .errors import ParameterError, UnattainableTargetError
from .passivity import PassivityCertificate, certify, is_hurwitz
from .plant import SENSORS
from .poly import _normalised, abs2, eval_jw, positive_real_roots, ratio_extrema, x_scale_pow2
from .problem import Problem, load_problem

TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------- rational TFs


@dataclass(frozen=True)
class Rational:
    """A real rational transfer function ``num(s)/den(s)``, ascending float coefficients."""

    num: tuple[float, ...]
    den: tuple[float, ...]

    @classmethod
    def of(cls, num: Sequence[Any], den: Sequence[Any]) -> Rational:
        n = [float(c) for c in num]
        d = [float(c) for c in den]
        while len(n) > 1 and n[-1] == 0.0:
            n.pop()
        while len(d) > 1 and d[-1] == 0.0:
            d.pop()
        return cls(tuple(n), tuple(d))

    def __call__(self, w: Any) -> np.ndarray:
        """Frequency response at ``w`` rad/s (complex)."""
        w = np.asarray(w, float)
        nr, ni = eval_jw(self.num, w)
        dr, di = eval_jw(self.den, w)
        return (nr + 1j * ni) / (dr + 1j * di)

    def mag(self, w: Any) -> np.ndarray:
        """``|G(jw)|`` at ``w`` rad/s."""
        return np.abs(self(w))

    @property
    def dc_gain(self) -> float:
        """``G(0)``; ``inf`` for a pole at the origin."""
        return self.num[0] / self.den[0] if self.den[0] != 0 else math.inf

    def poles(self) -> np.ndarray:
        """Roots of the denominator, rad/s."""
        return np.roots(self.den[::-1]) if len(self.den) > 1 else np.empty(0)

    def tf(self) -> control.TransferFunction:
        """As a :class:`control.TransferFunction` (python-control wants descending powers)."""
        return control.tf(list(self.num[::-1]), list(self.den[::-1]))


def bandwidth(h: Rational) -> float:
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
    roots = positive_real_roots(_normalised(e, ex)[0])
    x0 = 2.0**ex
    thr = h0 / math.sqrt(2.0)
    f = lambda w: float(h.mag(w)) - thr  # noqa: E731
    for xr in roots:
        w = math.sqrt(xr * x0)
        lo, hi = w * (1 - 1e-6), w * (1 + 1e-6)
        if f(lo) > 0 > f(hi):
            return brentq(f, lo, hi, xtol=1e-13 * w, rtol=1e-15)
    return math.inf


def peak_gain(h: Rational) -> tuple[float, float]:
    """Maximum of ``|H(jw)|`` over ``w >= 0`` and where it occurs (rad/s)."""
    val, x = max(ratio_extrema(abs2(list(h.num)), abs2(list(h.den))))
    return math.sqrt(max(val, 0.0)), math.sqrt(x)


def resonance_peak_db(h: Rational) -> float:
    """Resonance peak ``20 log10(max|H| / |H(0)|)`` in dB; 0 when ``|H|`` never exceeds ``|H(0)|``."""
    peak, _ = peak_gain(h)
    return 20.0 * math.log10(peak / abs(h.dc_gain))


def noise_asd(t: Rational, sigma: float, f_hz: Any) -> np.ndarray:
    """Noise amplitude spectral density ``|T(j 2 pi f)| sigma`` (the paper's N_n), at ``f_hz``."""
    return t.mag(TWO_PI * np.asarray(f_hz, float)) * sigma


def noise_rms(t: Rational, sigma: float, band_hz: tuple[float, float]) -> float:
    """RMS output torque from white sensor noise of standard deviation ``sigma`` spread over ``band_hz``.

    The noise has the flat one-sided PSD ``sigma^2 / (f_hi - f_lo)``, so
    ``T = 1`` returns ``sigma``: ``rms^2 = mean over the band of |T|^2 sigma^2``.
    """
    lo, hi = band_hz
    g = lambda f: float(t.mag(TWO_PI * f)) ** 2  # noqa: E731
    # split at the resonance and at decades so quad sees every feature
    _, wpk = peak_gain(t)
    pts = sorted({p for p in [wpk / TWO_PI] + [10.0**k for k in range(-3, 6)] if lo < p < hi})
    edges = [lo, *pts, hi]
    total = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", IntegrationWarning)
        for a, b in zip(edges, edges[1:]):
            try:
                total += quad(g, a, b, limit=200, epsabs=0.0, epsrel=1e-9)[0]
            except IntegrationWarning:  # roundoff-limited: a dense composite rule is exact enough
                f = np.linspace(a, b, 20001)
                total += float(np.trapezoid(t.mag(TWO_PI * f) ** 2, f))
    return sigma * math.sqrt(total / (hi - lo))


def impedance_db_mean(z: Rational, band_hz: tuple[float, float], n: int = 200) -> float:
    """Mean of ``20 log10 |Z|`` over ``n`` log-spaced frequencies in ``band_hz``, dB re 1 N m s/rad."""
    f = np.logspace(math.log10(band_hz[0]), math.log10(band_hz[1]), n)
    return float(np.mean(20.0 * np.log10(z.mag(TWO_PI * f))))


# --------------------------------------------------------------------- report


@dataclass(frozen=True)
class ClosedLoop:
    """Numeric closed loop of one controller: H, Z and a noise sensitivity per used sensor."""

    controller: Controller
    gains: Gains
    H: Rational
    Z: Rational
    T: dict[str, Rational]
    polys: ClosedLoopPolys

    def tf(self, which: str) -> control.TransferFunction:
        """Export ``"H"``, ``"Z"`` or ``"T_<sensor>"`` as a :class:`control.TransferFunction`."""
        if which == "H":
            return self.H.tf()
        if which == "Z":
            return self.Z.tf()
        if which.startswith("T_") and which[2:] in self.T:
            return self.T[which[2:]].tf()
        valid = ["H", "Z"] + [f"T_{s}" for s in self.T]
        raise ParameterError(f"unknown transfer function {which!r}; valid are {valid}")


def closed_loop(controller: Controller | str, problem: Problem, gains: Gains | None = None) -> ClosedLoop:
    """Build the numeric closed loop of ``controller`` on ``problem``.

    Parameters
    ----------
    controller : Controller or str
    problem : Problem
    gains : Gains, optional
        Defaults to the controller's analytic tuning for the problem.
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    g = ctrl.tune(problem) if gains is None else gains
    if not isinstance(g, ctrl.gains_type):
        raise ParameterError(
            f"{ctrl.name} takes {ctrl.gains_type.__name__}, got {type(g).__name__}"
        )
    p = ctrl.closed_loop(problem.plant, g)
    return ClosedLoop(
        controller=ctrl,
        gains=g,
        H=Rational.of(p.h_num, p.h_den),
        Z=Rational.of(p.z_num, p.char),
        T={s: Rational.of(p.t_num[s], p.char) for s in ctrl.sensors},
        polys=p,
    )


@dataclass(frozen=True)
class ControllerReport:
    """Every scalar metric of one controller's closed loop.

    Attributes
    ----------
    name : str
    gains : dict
        Gain values; add-ons include ``alpha`` and ``filter_hz``.
    dc_gain : float
    bandwidth_hz : float
        -3 dB torque bandwidth, Hz.
    resonance_peak_db : float
    stable : bool
        Closed loop exactly Hurwitz.
    poles : list of [re, im]
        Closed-loop poles, rad/s.
    passive : bool
        Exact passivity verdict of Z.
    min_re_z, min_re_z_hz : float
        Passivity margin (N m s/rad) and where, Hz (``None`` in JSON means infinity).
    passivity : str
        The certificate's one-line reason.
    impedance_db_mean : float
        Mean of 20 log10 |Z| over the problem's impedance band, dB.
    noise_rms : dict
        RMS torque (N m) from each used sensor's noise.
    noise_asd_peak : dict
        Peak noise ASD per used sensor, N m, with its frequency in Hz.
    """

    name: str
    gains: dict[str, float]
    dc_gain: float
    bandwidth_hz: float
    resonance_peak_db: float
    stable: bool
    poles: list[list[float]]
    passive: bool
    min_re_z: float
    min_re_z_hz: float
    passivity: str
    impedance_db_mean: float
    noise_rms: dict[str, float]
    noise_asd_peak: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: non-finite floats become ``None``."""
        return json_safe(asdict(self))


def json_safe(x: Any) -> Any:
    """Nested dicts/lists with numpy floats made plain and non-finite floats made ``None`` (JSON null)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.floating):
        x = float(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def report(cl: ClosedLoop, problem: Problem, certificate: PassivityCertificate | None = None) -> ControllerReport:
    """All metrics of a closed loop, with its exact passivity certificate."""
    exact = cl.controller.closed_loop(problem.plant, cl.gains, exact=True)  # built once, for both tests
    cert = certificate or certify(exact.z_num, exact.char)
    # exact like the certificate (which tested char); H's denominator is Lf * char
    stable = cert.stable and is_hurwitz(exact.h_den)
    rms, asd_peak = {}, {}
    for s, t in cl.T.items():
        sigma = problem.sensors.sigma(s)
        rms[s] = noise_rms(t, sigma, problem.analysis.noise_band_hz)
        pk, wpk = peak_gain(t)
        asd_peak[s] = {"asd": pk * sigma, "hz": wpk / TWO_PI}
    return ControllerReport(
        name=cl.controller.name,
        gains=cl.gains.as_dict(),
        dc_gain=cl.H.dc_gain,
        bandwidth_hz=bandwidth(cl.H) / TWO_PI if stable else math.nan,
        resonance_peak_db=resonance_peak_db(cl.H) if stable else math.nan,
        stable=stable,
        poles=[[float(p.real), float(p.imag)] for p in sorted(cl.H.poles(), key=lambda p: (p.real, p.imag))],
        passive=cert.passive,
        min_re_z=cert.min_re_z,
        min_re_z_hz=cert.min_re_z_hz,
        passivity=cert.reason,
        impedance_db_mean=impedance_db_mean(cl.Z, problem.analysis.impedance_band_hz),
        noise_rms=rms,
        noise_asd_peak=asd_peak,
    )


@dataclass(frozen=True)
class AnalysisResult:
    """Result of :func:`analyze`: one report per controller, and what was skipped and why."""

    problem: str
    controllers: list[ControllerReport]
    skipped: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        return {
            "problem": self.problem,
            "controllers": [r.to_dict() for r in self.controllers],
            "skipped": dict(self.skipped),
        }


def analyze(problem: Problem | str | None = None, controllers: Iterable[str] | None = None) -> AnalysisResult:
    """Analyse controllers on a problem with their analytic (or reference) gains.

    Parameters
    ----------
    problem : Problem, path or None
        None gives the built-in default problem.
    controllers : iterable of str, optional
        Controller names; default the paper's nine. Without a ``[cpid]`` table
        cpid is skipped (reported in ``skipped``) unless named explicitly, in
        which case that is an error.

    Raises
    ------
    UnknownControllerError, ParameterError, UnattainableTargetError
    """
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    explicit = controllers is not None
    names = list(controllers) if explicit else list(PAPER_CONTROLLERS)
    ctrls = [CONTROLLERS.get(n) or get_controller(n) for n in names]
    out, skipped = [], {}
    for c in ctrls:
        if _needs_cpid(c) and prob.cpid is None:
            msg = "the problem has no [cpid] table with reference gains (KPo, KIo, KDo, KPi, KIi)"
            if explicit:
                raise ParameterError(f"cannot analyse {c.name}: {msg}")
            skipped[c.name] = msg
            continue
        try:
            out.append(report(closed_loop(c, prob), prob))
        except UnattainableTargetError as exc:
            if explicit:
                raise
            skipped[c.name] = str(exc)
    return AnalysisResult(problem=prob.name, controllers=out, skipped=skipped)


def _needs_cpid(c: Controller) -> bool:
    while hasattr(c, "inner"):
        c = c.inner  # type: ignore[attr-defined]
    return c.name == "cpid"


__all__ = [
    "SENSORS",
    "AnalysisResult",
    "ClosedLoop",
    "ControllerReport",
    "Rational",
    "analyze",
    "bandwidth",
    "closed_loop",
    "impedance_db_mean",
    "noise_asd",
    "noise_rms",
    "peak_gain",
    "report",
    "resonance_peak_db",
]
