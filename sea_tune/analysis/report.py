"""Every metric of one closed loop, with its exact passivity certificate."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .._io import json_safe
from ..exact.passivity import PassivityCertificate, certify
from ..exact.sign import is_hurwitz
from ..model.problem import Problem
from ..units import TWO_PI
from .loops import ClosedLoop
from .metrics import (
    bandwidth,
    bandwidth_numeric,
    impedance_db_mean,
    loop_noise_rms,
    peak_gain,
    peak_numeric,
    resonance_peak_db,
    resonance_peak_db_numeric,
)
from .sampled import SampledLoop


@dataclass(frozen=True)
class ControllerReport:
    """Every scalar metric of one controller's loop, on the problem's model.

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
        Closed loop exactly stable (Hurwitz; Schur for the sampled loop).
    poles : list of [re, im]
        Closed-loop poles, rad/s (for the sampled loop ``log(z)/T``).
    passive : bool
        Passivity verdict of Z on ``passivity_band_hz``: exact for the ideal
        model, proved with ball arithmetic for the implementation model.
    min_re_z, min_re_z_hz : float
        Smallest Re Z on the band (N m s/rad) and where, Hz (``None`` in JSON means infinity).
    passivity : str
        The certificate's one-line reason.
    impedance_db_mean : float
        Mean of 20 log10 |Z| over the problem's impedance band, dB.
    noise_rms : dict
        RMS torque (N m) from each used sensor's noise.
    noise_asd_peak : dict
        Peak noise ASD per used sensor, N m, with its frequency in Hz.
    model : str
        ``"ideal"`` (the paper's continuous Section 3) or ``"implementation"``
        (sampled, delayed, filtered derivatives, leaky integrators).
    valid_below_hz : float
        The model describes the loop below this frequency (Nyquist for the
        implementation model; ``None`` in JSON, infinity, for the ideal one).
    passivity_band_hz : (float, float)
        The band ``passive`` certifies.
    first_nonpassive_hz : float or None
        First frequency above that band (below ``valid_below_hz``) where ``Re Z < 0``.
    margins : dict
        ``delay_ms``, ``gain_db``, ``phase_deg`` (and ``crossover_hz``) of the
        loop broken at the motor torque; ``delay_ms`` is 0 for an unstable loop.
    response : dict or None
        With ``analyze(..., response=N)``: H and Z on a log grid.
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
    model: str = "ideal"
    valid_below_hz: float = math.inf
    passivity_band_hz: tuple[float, float] = (0.0, math.inf)
    first_nonpassive_hz: float | None = None
    margins: dict[str, float] = field(default_factory=dict)
    response: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: non-finite floats become ``None``."""
        d = asdict(self)
        if d["response"] is None:
            del d["response"]
        return json_safe(d)


def report(loop: ClosedLoop | SampledLoop, problem: Problem, certificate: PassivityCertificate | None = None,
           *, response: int | None = None) -> ControllerReport:
    """All metrics of a loop, with its passivity certificate (exact, or proved on the band).

    Parameters
    ----------
    loop : ClosedLoop or SampledLoop
        The ideal continuous loop, or the sampled-data loop of the implementation model.
    problem : Problem
    certificate : PassivityCertificate, optional
        The ideal loop's exact certificate, if already computed.
    response : int, optional
        Also tabulate H and Z at this many log-spaced frequencies, up to the model's validity.
    """
    if isinstance(loop, SampledLoop):
        return _sampled_report(loop, problem, response)
    cl = loop
    exact = cl.controller.closed_loop(problem.plant, cl.gains, exact=True)  # built once, for both tests
    cert = certificate or certify(exact.z_num, exact.char)
    # exact like the certificate (which tested char); H's denominator is Lf * char
    stable = cert.stable and is_hurwitz(exact.h_den)
    rms = loop_noise_rms(cl, problem.analysis.noise_band_hz, {s: problem.sensors.sigma(s) for s in cl.T})
    asd_peak = {}
    for s, t in cl.T.items():
        sigma = problem.sensors.sigma(s)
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
        margins=cl.margins(stable).to_dict(),
        response=_response(cl, response, 1000.0),
    )


def _sampled_report(loop: SampledLoop, problem: Problem, response: int | None) -> ControllerReport:
    f_max = loop.valid_below_hz
    stable = loop.stable
    pas = loop.passivity()
    rms = loop_noise_rms(loop, problem.analysis.noise_band_hz, {s: problem.sensors.sigma(s) for s in loop.T})
    asd_peak = {}
    for s, t in loop.T.items():
        sigma = problem.sensors.sigma(s)
        pk, wpk = peak_numeric(t, f_max)
        asd_peak[s] = {"asd": pk * sigma, "hz": wpk / TWO_PI}
    return ControllerReport(
        name=loop.controller.name,
        gains=loop.gains.as_dict(),
        dc_gain=loop.H.dc_gain,
        bandwidth_hz=bandwidth_numeric(loop.H, f_max) / TWO_PI if stable else math.nan,
        resonance_peak_db=resonance_peak_db_numeric(loop.H, f_max) if stable else math.nan,
        stable=stable,
        poles=[[float(p.real), float(p.imag)] for p in sorted(loop.poles(), key=lambda p: (p.real, p.imag))],
        passive=pas.passive,
        min_re_z=pas.min_re_z,
        min_re_z_hz=pas.min_re_z_hz,
        passivity=pas.reason,
        impedance_db_mean=impedance_db_mean(loop.Z, problem.analysis.impedance_band_hz),
        noise_rms=rms,
        noise_asd_peak=asd_peak,
        model="implementation",
        valid_below_hz=f_max,
        passivity_band_hz=pas.band_hz,
        first_nonpassive_hz=pas.first_nonpassive_hz,
        margins=loop.margins().to_dict(),
        response=_response(loop, response, f_max * (1 - 1e-9)),
    )


def _response(loop: Any, n: int | None, f_max_hz: float) -> dict[str, Any] | None:
    """H and Z at ``n`` log-spaced frequencies from 0.01 Hz to ``f_max_hz``: magnitude and phase in degrees."""
    if n is None:
        return None
    f = np.logspace(-2, math.log10(f_max_hz), n)
    out: dict[str, Any] = {"frequency_hz": f.tolist()}
    for name, tf in (("H", loop.H), ("Z", loop.Z)):
        v = tf(TWO_PI * f)
        out[name] = {"magnitude": np.abs(v).tolist(), "phase_deg": np.degrees(np.unwrap(np.angle(v))).tolist()}
    return out


@dataclass(frozen=True)
class AnalysisResult:
    """Result of :func:`analyze`: one report per controller, and what was skipped and why.

    ``implementation`` echoes the problem's ``[implementation]`` table (None for the ideal model).
    """

    problem: str
    controllers: list[ControllerReport]
    skipped: dict[str, str]
    implementation: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict, as ``sea-tune analyze --json`` prints it."""
        return {
            "problem": self.problem,
            "model": "ideal" if self.implementation is None else "implementation",
            "implementation": self.implementation,
            "controllers": [r.to_dict() for r in self.controllers],
            "skipped": dict(self.skipped),
        }
