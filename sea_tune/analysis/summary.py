"""The analysis summary of one loop: every scalar metric, with its passivity verdict (:func:`summarize`).

One function for both models: it asks the :class:`~sea_tune.analysis.loops.Loop`
for each metric, and the loop computes it the way its model needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from .._io import json_safe
from ..model.problem import Problem
from ..units import TWO_PI
from .loops import Loop
from .metrics import impedance_db_mean


@dataclass(frozen=True)
class LoopSummary:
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
    step : dict
        The torque's response to a unit step of ``tau_d`` on the model in use
        (:class:`~sea_tune.analysis.step.StepInfo`): ``overshoot_pct``,
        ``rise_time_ms`` (10-90 %), ``settling_time_ms`` (within
        ``settling_band`` of the final value), ``peak_time_ms``,
        ``steady_state_error``, ``undershoot_pct``; on the implementation
        model, of the continuous spring torque, between samples too.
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
    bandwidth_check: str = "roots"
    resonance_peak_check: str = "roots"
    step: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: non-finite floats become ``None``."""
        d = asdict(self)
        if d["response"] is None:
            del d["response"]
        return json_safe(d)


def summarize(loop: Loop, problem: Problem, *, response: int | None = None, prove_bandwidth: bool = False,
              settling_band: float = 0.02) -> LoopSummary:
    """All metrics of a loop, with its passivity verdict (exact, or proved on the band).

    Parameters
    ----------
    loop : Loop
        The ideal continuous loop or the sampled-data loop of the implementation model
        (:func:`sea_tune.closed_loop` builds the one the problem describes).
    problem : Problem
        Its sensors' noise and the analysis bands.
    response : int, optional
        Also tabulate H and Z at this many log-spaced frequencies (:meth:`Loop.log_grid_hz`).
    prove_bandwidth : bool
        Prove the sampled loop's bandwidth (:meth:`Loop.checked_bandwidth_hz`, about 0.1-0.2 s a loop): the
        tuner's results do; the analysis of nine loops gives the float figure and says it is sampled.
    settling_band : float
        The step's settling band, a fraction of the final value in (0, 1) (:meth:`Loop.step_info`).

    The summary says how its bandwidth and peak were found (``bandwidth_check``, ``resonance_peak_check``):
    ``"roots"`` (the ideal loop's, from every real root of a polynomial, no grid), ``"proved"`` (no
    crossing below the figure, proved in ball arithmetic), or ``"sampled"`` (a dense grid and zoomed grids,
    which can step over a dip narrower than their spacing).
    """
    stable = loop.stable
    pas = loop.passivity()
    bw, bw_check = loop.checked_bandwidth_hz() if prove_bandwidth else (loop.bandwidth_hz(), loop.figures_found_by)
    sigmas = {s: problem.sensors.sigma(s) for s in loop.T}
    asd_peak = {}
    for s, t in loop.T.items():
        pk, wpk = loop.peak_gain(t)
        asd_peak[s] = {"asd": pk * sigmas[s], "hz": wpk / TWO_PI}
    return LoopSummary(
        name=loop.controller.name,
        gains=loop.gains.as_dict(),
        dc_gain=loop.H.dc_gain,
        bandwidth_hz=bw,
        resonance_peak_db=loop.peak_db(),
        stable=stable,
        poles=[[float(p.real), float(p.imag)] for p in sorted(loop.poles(), key=lambda p: (p.real, p.imag))],
        passive=pas.passive,
        min_re_z=pas.min_re_z,
        min_re_z_hz=pas.min_re_z_hz,
        passivity=pas.reason,
        impedance_db_mean=impedance_db_mean(loop.Z, problem.analysis.impedance_band_hz),
        noise_rms=loop.noise_rms(problem.analysis.noise_band_hz, sigmas),
        noise_asd_peak=asd_peak,
        model=loop.model,
        valid_below_hz=loop.valid_below_hz,
        passivity_band_hz=pas.band_hz,
        first_nonpassive_hz=pas.first_nonpassive_hz,
        margins=loop.margins().to_dict(),
        response=None if response is None else loop.response(loop.log_grid_hz(response)).to_dict(("H", "Z")),
        bandwidth_check=bw_check,
        resonance_peak_check=loop.figures_found_by,
        step=loop.step_info(settling_band).to_dict(),
    )


@dataclass(frozen=True)
class AnalysisResult:
    """Result of :func:`analyze`: one summary per controller, and what was skipped and why.

    ``implementation`` echoes the problem's ``[implementation]`` table (None for the ideal model).
    """

    problem: str
    controllers: list[LoopSummary]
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
