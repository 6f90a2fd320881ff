"""The paper's three experiments on the bench (Section 4, "Identification experiments").

* :class:`TorqueId` (a): torque tracking, output locked: 47 log-spaced
  frequencies over 0.05-80 Hz, each sine 15 periods, 0.1 s pauses of zero
  torque between them; amplitudes 20 N m up to 1 Hz, 10 N m up to 10 Hz,
  5 N m above, and for 40 Hz targets 2.5 N m from 16 Hz (MRAC 1 N m).
* :class:`ImpedanceId` (b): apparent impedance, ``tau_d = 0``, output
  velocity prescribed: sines at 0.1, 0.15, 0.2, 0.3, ..., 1, 1.5, 2, 3, ...,
  10 Hz with the paper's amplitudes (0.5 to 3 rad/s), 15 periods or at least
  5 s, 0.1 s pauses at rest between them; the identification skips the first
  five repetitions (the paper uses the last 10 of 15).
* :class:`Impact` (c): the output is free, with the load inertia; the
  actuator itself speeds it up to 4 rad/s towards the upper end stop (a PI
  loop on the output velocity sets ``tau_d``), and ``tau_d`` is set to zero
  0.04 rad before the stop, as in the paper; the output then hits the stop.

Each frequency is moved slightly (at most 0.3 % at 80 Hz) so that the
sine is a whole number of samples: 15 periods for the torque sines, one
period for the velocity sines (the identification's settling skip: :mod:`.identify`).
A run whose signals are not finite raises :class:`BenchDiverged`; results report saturation.

:func:`simulate` runs one of them and returns the log and its result
(identified points, or the impact's metrics).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import ParameterError, SeaTuneError
from ..model.controllers import Controller, get_controller
from ..model.gains import Gains
from ..model.problem import Problem, load_problem
from ..units import TWO_PI
from .identify import IdentificationResult, identify
from .logs import BenchLog
from .plant import BenchSettings, Drive, run
from .program import ControllerProgram, build_program
from .step import StepResult, TorqueStep, step_metrics

__all__ = ["EXPERIMENTS", "BenchDiverged", "Impact", "ImpactResult", "ImpedanceId", "Simulation", "TorqueId", "adaptation_summary",
           "impact_metrics", "simulate"]

EXPERIMENTS = ("torque-id", "impedance-id", "impact", "step")


class BenchDiverged(SeaTuneError):
    """A simulated run whose signals are not finite: the loop diverged (the CLI exits 1 with the reason)."""


def _snap(f: np.ndarray, samples_per: float, fs: float) -> np.ndarray:
    """Frequencies moved so that ``samples_per`` periods are a whole number of samples."""
    n = np.maximum(np.round(samples_per * fs / f), 1)
    return samples_per * fs / n


@dataclass(frozen=True)
class TorqueId:
    """Protocol (a): torque-tracking identification with the output locked.

    Parameters
    ----------
    frequencies_hz : tuple of float
    amplitudes_nm : tuple of float
        Sine amplitude at each frequency, N m.
    repetitions : int
        Periods of each sine.
    pause_s : float
        Zero-torque pause before each sine and after the last, s.
    """

    frequencies_hz: tuple[float, ...]
    amplitudes_nm: tuple[float, ...]
    repetitions: int = 15
    pause_s: float = 0.1

    @classmethod
    def paper(cls, problem: Problem, controller: str, sample_hz: float, *, band_hz: tuple[float, float] = (0.05, 80.0),
              count: int = 47) -> TorqueId:
        """The paper's protocol for a controller and target (``band_hz``/``count`` give shorter variants)."""
        f = _snap(np.logspace(math.log10(band_hz[0]), math.log10(band_hz[1]), count), 15, sample_hz)
        amp = np.where(f <= 1.0, 20.0, np.where(f <= 10.0, 10.0, 5.0))
        if problem.target.bandwidth_hz >= 40.0:  # the paper's 40 Hz conditions
            amp = np.where(f >= 16.0, 1.0 if controller.split("-")[0] == "mrac" else 2.5, amp)
        return cls(tuple(float(x) for x in f), tuple(float(a) for a in amp))

    def signals(self, fs: float) -> tuple[np.ndarray, np.ndarray]:
        """``tau_d`` and ``excitation_hz`` at each controller sample."""
        pause = int(round(self.pause_s * fs))
        parts_t, parts_f = [np.zeros(pause)], [np.zeros(pause)]
        for f, a in zip(self.frequencies_hz, self.amplitudes_nm):
            n = int(round(self.repetitions * fs / f))
            parts_t += [a * np.sin(TWO_PI * f / fs * np.arange(n)), np.zeros(pause)]
            parts_f += [np.full(n, f), np.zeros(pause)]
        return np.concatenate(parts_t), np.concatenate(parts_f)

    def to_dict(self) -> dict[str, Any]:
        return {"frequencies_hz": list(self.frequencies_hz), "amplitudes_nm": list(self.amplitudes_nm),
                "repetitions": self.repetitions, "pause_s": self.pause_s}


#: the paper's impedance frequencies (Hz) and velocity amplitudes (rad/s)
_Z_FREQS = (0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)


def _z_amplitude(f: float) -> float:
    for top, a in ((0.15, 0.5), (0.3, 1.0), (0.6, 1.5), (1.0, 2.0), (2.0, 2.5)):
        if f <= top * (1 + 1e-9):
            return a
    return 3.0


@dataclass(frozen=True)
class ImpedanceId:
    """Protocol (b): apparent-impedance identification, prescribed output velocity, ``tau_d = 0``.

    Parameters
    ----------
    frequencies_hz, amplitudes_rad_s : tuple of float
    repetitions : int
        Periods of each sine, at least.
    min_duration_s : float
        Each sine lasts at least this long (whole periods), s.
    pause_s : float
        Rest between the sines, s.
    """

    frequencies_hz: tuple[float, ...]
    amplitudes_rad_s: tuple[float, ...]
    repetitions: int = 15
    min_duration_s: float = 5.0
    pause_s: float = 0.1

    @classmethod
    def paper(cls, sample_hz: float, *, up_to_hz: float = 10.0) -> ImpedanceId:
        nominal = [x for x in _Z_FREQS if x <= up_to_hz * (1 + 1e-9)]
        f = _snap(np.array(nominal), 1, sample_hz)  # amplitudes by the nominal band, before the snap
        return cls(tuple(float(x) for x in f), tuple(_z_amplitude(x) for x in nominal))

    def signals(self, fs: float, substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Velocity at each sub-step boundary, acceleration and ``excitation_hz`` at each sample."""
        pause = int(round(self.pause_s * fs))
        vel, acc, exc = [np.zeros(pause * substeps)], [np.zeros(pause)], [np.zeros(pause)]
        for f, a in zip(self.frequencies_hz, self.amplitudes_rad_s):
            periods = max(self.repetitions, math.ceil(self.min_duration_s * f - 1e-9))
            n = int(round(periods * fs / f))
            w = TWO_PI * f
            ts = np.arange(n * substeps) / (fs * substeps)
            vel += [a * np.sin(w * ts), np.zeros(pause * substeps)]
            acc += [a * w * np.cos(w * np.arange(n) / fs), np.zeros(pause)]
            exc += [np.full(n, f), np.zeros(pause)]
        v = np.concatenate(vel + [np.zeros(1)])
        return v, np.concatenate(acc), np.concatenate(exc)

    def to_dict(self) -> dict[str, Any]:
        return {"frequencies_hz": list(self.frequencies_hz), "amplitudes_rad_s": list(self.amplitudes_rad_s),
                "repetitions": self.repetitions, "min_duration_s": self.min_duration_s, "pause_s": self.pause_s}


@dataclass(frozen=True)
class Impact:
    """Protocol (c): impact on the upper end stop.

    Parameters
    ----------
    approach_velocity : float
        Output velocity the drive reaches, rad/s.
    release_distance : float
        The drive lets go (and ``tau_d`` is zero) this far before the stop, rad.
    ramp_s : float
        Smooth (raised-cosine) ramp up to the approach velocity, s.
    after_s : float
        Simulated time after the release, s.
    rest_velocity : float
        The output is at rest once ``|theta_dot|`` stays below this, rad/s.
    drive_hz : float
        Crossover of the approach's PI velocity loop, Hz.
    drive_limit : float
        Largest ``|tau_d|`` the approach asks for, N m.
    """

    approach_velocity: float = 4.0
    release_distance: float = 0.04
    ramp_s: float = 0.1
    after_s: float = 3.0
    rest_velocity: float = 0.05
    drive_hz: float = 5.0
    drive_limit: float = 30.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def drive(self, s: BenchSettings, fs: float) -> Drive:
        """The approach: reference velocity and feed-forward per sample, and the PI loop's gains.

        The loop crosses over at ``drive_hz`` on the load inertia (``kv = J_L w``)
        with its integral corner a fifth below, so every controller but a very
        stiff one (FSFm, whose ``Z(0)`` asks for more than ``drive_limit``)
        reaches the approach velocity; the run lasts one second more than the
        nominal approach, then ``after_s``.
        """
        hi = s.end_stops[1]
        release = hi - self.release_distance
        v, tr = self.approach_velocity, self.ramp_s
        if release <= 0.5 * v * tr:
            raise ParameterError(
                f"the impact drive needs {0.5 * v * tr:g} rad to reach {v:g} rad/s but the upper end stop is at "
                f"{hi:g} rad; raise bench.end_stops[1] or shorten the ramp"
            )
        t_release = tr + (release - 0.5 * v * tr) / v
        n = int(math.ceil((t_release + 1.0 + self.after_s) * fs))
        t = np.arange(n) / fs
        vel = np.where(t < tr, 0.5 * v * (1 - np.cos(np.pi * t / tr)), v)
        acc = np.where(t < tr, 0.5 * v * np.pi / tr * np.sin(np.pi * t / tr), 0.0)
        w = TWO_PI * self.drive_hz
        kv = s.load_inertia * w
        return Drive(vel, s.load_inertia * acc, kv, kv * w / 5.0, self.drive_limit, release)


@dataclass(frozen=True)
class ImpactResult:
    """The impact's metrics.

    Attributes
    ----------
    approach_velocity : float
        Output velocity at first contact, rad/s.
    rebound_velocity : float
        Largest ``|theta_dot|`` after the output leaves the stop, rad/s.
    rebound_ratio : float
        ``rebound_velocity / approach_velocity``; below 1 for a passive actuator.
    came_to_rest : bool
    time_to_rest_s : float or None
        From first contact until ``|theta_dot|`` stays below ``rest_velocity``, s.
    zero_crossings : int
        Sign changes of ``theta_dot`` (counting only samples where
        ``|theta_dot| >= rest_velocity``) from the end of the last contact
        until rest (or the end): the post-impact oscillation. 0 when the
        output glides from its rebound to rest.
    decay_ratio : float or None
        Mean ratio of successive peaks of ``|theta_dot|`` over the same
        span, one peak per half-cycle (below 1 decays; None with fewer
        than two half-cycles).
    peak_contact_torque : float
        Largest end-stop contact torque, N m.
    peak_spring_torque : float
        Largest ``|tau_k|``, N m.
    contacts : int
        Separate contacts with the stops.
    saturation : float or None
        Fraction of the run's samples whose commanded torque exceeds the
        torque limit (None when the log has no ``tau_m``).
    """

    approach_velocity: float
    rebound_velocity: float
    rebound_ratio: float
    came_to_rest: bool
    time_to_rest_s: float | None
    zero_crossings: int
    decay_ratio: float | None
    peak_contact_torque: float
    peak_spring_torque: float
    contacts: int
    saturation: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ImpactResult:
        return cls(**d)


def impact_metrics(log: BenchLog, rest_velocity: float, torque_limit: float = math.inf) -> ImpactResult:
    """The impact's metrics from its log (see :class:`ImpactResult`; ``torque_limit`` in N m)."""
    fs = log.sample_hz
    v = np.asarray(log["theta_dot"], float)
    fc = np.asarray(log["contact_torque"], float)
    touching = fc != 0
    if not touching.any():
        raise ParameterError("the output never reached the end stop: raise the run time or check bench.end_stops")
    k_in = int(np.argmax(touching))
    starts = np.nonzero(touching[1:] & ~touching[:-1])[0]
    contacts = int(starts.size + (1 if touching[0] else 0))
    v_in = abs(float(v[k_in - 1])) if k_in > 0 else abs(float(v[k_in]))
    rel = np.nonzero(~touching[k_in:])[0]
    k_sep = k_in + int(rel[0]) if rel.size else v.size
    after = v[k_sep:]
    v_out = float(np.max(np.abs(after))) if after.size else 0.0
    moving = np.nonzero(np.abs(v[k_in:]) >= rest_velocity)[0]
    k_rest = k_in + int(moving[-1]) + 1 if moving.size else k_in
    rest = k_rest < v.size
    # the oscillation after the impact: from the end of the last contact (a rebound often touches the
    # stop twice within a few ms), half-cycles above the rest velocity only (noise flips the sign below it)
    k_free = int(np.nonzero(touching)[0][-1]) + 1
    seg = v[k_free:max(k_rest, k_free)]
    seg = seg[np.abs(seg) >= rest_velocity]
    sgn = np.sign(seg)
    crossings = int(np.count_nonzero(np.diff(sgn) != 0)) if sgn.size > 1 else 0
    decay = _peak_decay(seg)
    return ImpactResult(
        approach_velocity=v_in,
        rebound_velocity=v_out,
        rebound_ratio=v_out / v_in if v_in > 0 else math.inf,
        came_to_rest=bool(rest),
        time_to_rest_s=(k_rest - k_in) / fs if rest else None,
        zero_crossings=crossings,
        decay_ratio=decay,
        peak_contact_torque=float(np.max(np.abs(fc))),
        peak_spring_torque=float(np.max(np.abs(log["tau_k_true"]))),
        contacts=contacts,
        saturation=float(np.mean(np.abs(log["tau_m"]) > torque_limit)) if "tau_m" in log.columns else None,
    )


def _peak_decay(v: np.ndarray) -> float | None:
    """Mean ratio of successive half-cycle peaks of ``|v|`` (lobes between sign changes)."""
    if v.size < 2:
        return None
    s = np.sign(v)
    cuts = np.nonzero(np.diff(s) != 0)[0] + 1
    lobes = [np.max(np.abs(x)) for x in np.split(v, cuts) if x.size]
    if len(lobes) < 2:
        return None
    r = [b / a for a, b in zip(lobes[:-1], lobes[1:]) if a > 0]
    return float(np.mean(r)) if r else None


# -------------------------------------------------------------- simulate


@dataclass(frozen=True)
class Simulation:
    """One simulated experiment.

    Attributes
    ----------
    experiment : str
    controller : str
    log : BenchLog
    result : IdentificationResult or ImpactResult
    program : ControllerProgram
        The controller as it ran.
    settings : BenchSettings
    simulated_s : float
        Simulated time, s.
    wall_s : float
        Wall time of the run (controller and plant), s.
    adaptation : dict or None
        MRAC only: its adaptation settings, the range its adaptive terms
        covered, and ``frozen_loop_stable`` (see :func:`adaptation_summary`).
    """

    experiment: str
    controller: str
    log: BenchLog = field(repr=False)
    result: IdentificationResult | ImpactResult | StepResult
    program: ControllerProgram = field(repr=False)
    settings: BenchSettings
    simulated_s: float
    wall_s: float
    adaptation: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The result as plain data (the log is written separately, as CSV)."""
        out = {"experiment": self.experiment, "controller": self.controller, **self.result.to_dict(),
               "simulated_s": self.simulated_s, "wall_s": self.wall_s,
               "speed_x_real_time": self.simulated_s / self.wall_s if self.wall_s > 0 else None,
               "settings": self.settings.to_dict()}
        if self.adaptation is not None:
            out["adaptation"] = self.adaptation
        return out


def adaptation_summary(controller: Controller, problem: Problem, gains: Gains, program: ControllerProgram,
                       log: BenchLog) -> dict[str, Any] | None:
    """What MRAC's adaptation did in a run: its settings and the range of ``c_hat`` and ``b_hat``.

    ``frozen_loop_stable`` says whether the linear loop the analysis would
    give with the adaptive terms frozen is stable at every corner of that
    range (None when nothing adapted). False means the adaptation left the
    range where even its frozen loop is stable: it diverged. True does not
    prove the time-varying loop stable. None for controllers without
    adaptation.
    """
    from ..design.rules import closed_loop

    ad = program.adaptation
    if ad is None:
        return None
    c, b = np.asarray(log["c_hat"], float), np.asarray(log["b_hat"], float)

    def span(x: np.ndarray, start: float) -> dict[str, float]:
        return {"start": start, "min": float(np.min(x)), "max": float(np.max(x)), "end": float(x[-1])}

    stable: bool | None = None
    if ad.adapt_c or ad.adapt_b:
        corners = {(ci, bi) for ci in (float(np.min(c)), float(np.max(c))) for bi in (float(np.min(b)), float(np.max(b)))}
        stable = all(math.isfinite(ci) and math.isfinite(bi)
                     and closed_loop(controller, problem, replace(gains, c_hat=ci, b_hat=bi)).stable  # type: ignore[type-var]
                     for ci, bi in sorted(corners))
    return {"rho": ad.rho, "sigma": ad.sigma, "adapt_c": ad.adapt_c, "adapt_b": ad.adapt_b,
            "c_hat": span(c, ad.c0), "b_hat": span(b, ad.b0), "frozen_loop_stable": stable}


def simulate(experiment: str, controller: Controller | str, problem: Problem | str | None = None, *,
             gains: Gains | None = None, linear: bool = False, seed: int | None = None,
             settings: BenchSettings | None = None, protocol: TorqueId | ImpedanceId | Impact | TorqueStep | None = None,
             progress: Callable[[float], None] | None = None, settling_band: float = 0.02) -> Simulation:
    """Run one of the paper's experiments on the bench.

    Parameters
    ----------
    experiment : {"torque-id", "impedance-id", "impact", "step"}
    controller : Controller or str
    problem : Problem, path or None
        Needs an ``[implementation]`` table (the default problem has one); its
        ``[bench]`` table gives the settings.
    gains : Gains, optional
        Default: the paper's analytic tuning (:func:`sea_tune.analytic_gains`).
    linear : bool
        No friction, cogging, saturation, quantisation, noise or adaptation.
    seed : int, optional
        Overrides ``bench.seed``.
    settings : BenchSettings, optional
        Overrides the problem's ``[bench]`` table.
    protocol : TorqueId, ImpedanceId, Impact or TorqueStep, optional
        Default: the paper's (a 10 N m step for ``step``).
    progress : callable, optional
        Called with the fraction done.
    settling_band : float
        ``step``: its figures' settling band, a fraction of the final value in (0, 1).
    """
    from ..design.rules import analytic_gains

    if experiment not in EXPERIMENTS:
        raise ParameterError(f"unknown experiment {experiment!r}; choose one of {', '.join(EXPERIMENTS)}")
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    if prob.implementation is None:
        raise ParameterError("the bench runs the implementation model: the problem needs an [implementation] table")
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    g = analytic_gains(ctrl, prob) if gains is None else gains
    s = settings if settings is not None else BenchSettings.from_problem(prob)
    s = replace(s, seed=seed) if seed is not None else s
    s = s.linear() if linear else s
    fs = prob.implementation.sample_hz
    prog = build_program(ctrl, prob.plant, g, prob.implementation, adapt=s.adapt, adapt_b=s.adapt_b)
    meta = {"protocol": experiment, "controller": ctrl.name, "problem": prob.name, "seed": str(s.seed),
            "linear": str(linear).lower(), "sample_hz": f"{fs:g}", "substeps": str(s.substeps),
            "torque_limit": repr(s.torque_limit)}
    t0 = time.perf_counter()
    proto, exc, sig = _run_protocol(experiment, protocol, prog, prob, ctrl, s, progress)
    wall = time.perf_counter() - t0
    n = exc.size
    log = BenchLog({"time_s": np.arange(n) / fs, "excitation_hz": exc, **sig}, meta)
    if (bad := log.first_non_finite(("tau_k_true", "q_dot_true", "theta_dot", "tau_m"))) is not None:
        raise BenchDiverged(f"the simulation diverged: {bad[0]} is not finite from time_s = {bad[1]:.6g} s (bench."
                            f"torque_limit = {s.torque_limit:g}); check the gains and the [bench] values")
    result: IdentificationResult | ImpactResult | StepResult = (
        step_metrics(log, proto, fs, s.torque_limit, settling_band) if isinstance(proto, TorqueStep) else
        impact_metrics(log, proto.rest_velocity, s.torque_limit) if isinstance(proto, Impact) else
        identify(log, "torque" if experiment == "torque-id" else "impedance", torque_limit=s.torque_limit,
                 torque_sigma=prob.sensors.torque if s.noise else None))
    return Simulation(experiment, ctrl.name, log, result, prog, s, n / fs, wall,
                      adaptation_summary(ctrl, prob, g, prog, log))


def _run_protocol(experiment: str, protocol: Any, prog: ControllerProgram, prob: Problem, ctrl: Controller,
                  s: BenchSettings, progress: Callable[[float], None] | None) -> tuple[Any, np.ndarray, dict[str, np.ndarray]]:
    """Run one experiment's protocol (the paper's by default): the protocol, the excitation per sample, the signals."""
    fs = prog.sample_hz
    if experiment in ("torque-id", "step"):
        proto = protocol if protocol is not None else (TorqueId.paper(prob, ctrl.name, fs) if experiment == "torque-id" else TorqueStep())
        if not isinstance(proto, TorqueId if experiment == "torque-id" else TorqueStep):
            raise ParameterError(f"{experiment} takes a {'TorqueId' if experiment == 'torque-id' else 'TorqueStep'} protocol")
        tau_d, exc = proto.signals(fs)
        return proto, exc, run(prog, prob, s, output="locked", tau_d=tau_d, progress=progress)
    if experiment == "impedance-id":
        proto = protocol if protocol is not None else ImpedanceId.paper(fs)
        if not isinstance(proto, ImpedanceId):
            raise ParameterError("impedance-id takes an ImpedanceId protocol")
        vel, acc, exc = proto.signals(fs, s.substeps)
        return proto, exc, run(prog, prob, s, output="prescribed", tau_d=np.zeros(exc.size), velocity=vel,
                               acceleration=acc, progress=progress)
    proto = protocol if protocol is not None else Impact()
    if not isinstance(proto, Impact):
        raise ParameterError("impact takes an Impact protocol")
    drv = proto.drive(s, fs)
    return proto, np.zeros(drv.velocity.size), run(prog, prob, s, output="free", drive=drv, progress=progress)
