"""Identification by the FFT ratio at the excitation frequencies, as the paper does (Section 4).

A log is cut into *segments*, the maximal runs of samples with the same
non-zero ``excitation_hz``. In each segment the response is the ratio of
the discrete Fourier coefficients, at exactly the excitation frequency, of
the measured torque and of the excitation:

* ``kind="torque"``: ``H = F[tau_k] / F[tau_d]`` over the whole excitation
  (the paper's "full excitation period"), output locked;
* ``kind="impedance"``: ``Z = -F[tau_k] / F[theta_dot]`` over the
  repetitions after the first five (the paper uses the last 10 of 15).

The window is the largest whole number of periods that ends with the
segment (whole samples when the period is); the simulator chooses its
frequencies so that it is exact, which leaves no leakage.

**Oscillation between excitations** (the paper's 40 Hz finding) is measured
in the pauses of a torque identification, when a stable loop has long
settled (50 ms is more than five time constants of any loop with a
bandwidth of 20 Hz or more). Two figures per pause, both about the mean
of the measured torque:

* its *amplitude*: the RMS over the second half of the pause;
* its *persistence*: the RMS over the last quarter divided by the RMS over
  the third quarter (1 for a sustained oscillation or for noise; a ringing
  that decays is below it).

A stable loop leaves sensor noise, at about the torque sensor's sigma; a
loop that oscillates by itself leaves its oscillation. The loop is called
*oscillating* when, over the pauses, the median amplitude exceeds
``10 sigma`` of the torque sensor (20 dB above the noise floor) and the
median persistence is at least 0.75 (the oscillation loses less than a
quarter of its amplitude in the last 25 ms of a 0.1 s pause: it is
sustained, not the ringing of a lightly damped loop). The figures these
thresholds were set from: ``docs/design-notes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..units import TWO_PI
from .logs import BenchLog, LogFormatError, required_columns

__all__ = ["IdentificationResult", "PauseOscillation", "Point", "identify", "pause_oscillation", "segments"]

#: repetitions skipped for settling, and the fewest periods a segment must leave
SKIP_PERIODS = {"torque": 0, "impedance": 5}
MIN_PERIODS = 3.0
#: the thresholds of :func:`pause_oscillation`: amplitude in units of the torque sensor's sigma, and persistence
OSCILLATION_SIGMAS = 10.0
SUSTAINED_RATIO = 0.75


@dataclass(frozen=True)
class Point:
    """One identified frequency.

    Attributes
    ----------
    frequency_hz : float
    magnitude : float
        ``|H|`` (dimensionless) or ``|Z|`` (N m s/rad).
    phase_deg : float
        In (-180, 180].
    periods : float
        Periods of the excitation the ratio was taken over.
    """

    frequency_hz: float
    magnitude: float
    phase_deg: float
    periods: float

    @property
    def value(self) -> complex:
        return self.magnitude * complex(math.cos(math.radians(self.phase_deg)), math.sin(math.radians(self.phase_deg)))

    def to_dict(self) -> dict[str, float]:
        return {"frequency_hz": self.frequency_hz, "magnitude": self.magnitude, "phase_deg": self.phase_deg,
                "periods": self.periods}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Point:
        return cls(float(d["frequency_hz"]), float(d["magnitude"]), float(d["phase_deg"]), float(d["periods"]))


@dataclass(frozen=True)
class PauseOscillation:
    """Torque in the pauses of a torque identification (see the module docstring).

    Attributes
    ----------
    median_rms : float
        Median over the pauses of the RMS torque in their second half, N m.
    max_rms : float
    fraction_above : float
        Share of the pauses above the threshold.
    threshold : float
        ``10 sigma`` of the torque sensor, N m.
    persistence : float
        Median over the pauses of the RMS in their last quarter over the RMS
        in their third quarter (below 1: the torque decays).
    oscillating : bool
        ``median_rms > threshold`` and ``persistence >= 0.75``.
    pauses : int
    """

    median_rms: float
    max_rms: float
    fraction_above: float
    threshold: float
    persistence: float
    oscillating: bool
    pauses: int

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PauseOscillation:
        return cls(**d)


@dataclass(frozen=True)
class IdentificationResult:
    """Identified points of a torque (``H``) or impedance (``Z``) identification.

    Attributes
    ----------
    kind : str
        ``"torque"`` or ``"impedance"``.
    points : tuple of Point
    pause : PauseOscillation or None
        Torque identifications with pauses and a known sensor sigma.
    """

    kind: str
    points: tuple[Point, ...]
    pause: PauseOscillation | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": [p.to_dict() for p in self.points],
                "pause_oscillation": None if self.pause is None else self.pause.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IdentificationResult:
        pause = d.get("pause_oscillation")
        return cls(d["kind"], tuple(Point.from_dict(p) for p in d["points"]),
                   None if pause is None else PauseOscillation.from_dict(pause))

    def frequencies_hz(self) -> np.ndarray:
        return np.array([p.frequency_hz for p in self.points])

    def values(self) -> np.ndarray:
        """The identified complex responses."""
        return np.array([p.value for p in self.points])


def segments(excitation_hz: np.ndarray) -> list[tuple[int, int, float]]:
    """Maximal runs ``[start, stop)`` of one non-zero excitation frequency, with it."""
    f = np.asarray(excitation_hz, float)
    change = np.nonzero(np.diff(f) != 0)[0] + 1
    bounds = np.concatenate([[0], change, [f.size]])
    return [(int(a), int(b), float(f[a])) for a, b in zip(bounds[:-1], bounds[1:]) if f[a] != 0]


def identify(log: BenchLog, kind: str, *, torque_sigma: float | None = None, where: str = "log") -> IdentificationResult:
    """H or Z at each excitation frequency of a log.

    Parameters
    ----------
    log : BenchLog
    kind : {"torque", "impedance"}
    torque_sigma : float, optional
        Torque-sensor noise sigma, N m: with it, a torque identification
        also measures the oscillation in its pauses (:func:`pause_oscillation`).
    where : str
        Name of the log, for messages.

    Raises
    ------
    LogFormatError
        Missing columns, non-uniform or gappy sampling, no excitation, or a
        segment with too few periods.
    """
    required_columns(kind)
    log.check(kind, where)
    fs = log.sample_hz
    segs = segments(log["excitation_hz"])
    if not segs:
        raise LogFormatError(f"{where}: excitation_hz is 0 everywhere; mark each sine's samples with its frequency in Hz")
    bad = next((f for _, _, f in segs if not (0 < f < fs / 2)), None)
    if bad is not None:
        raise LogFormatError(f"{where}: excitation_hz = {bad:g} must lie between 0 and the Nyquist frequency {fs / 2:g} Hz")
    num_col, den_col, sign = ("tau_k", "tau_d", 1.0) if kind == "torque" else ("tau_k", "theta_dot", -1.0)
    num, den = log[num_col], log[den_col]
    skip = SKIP_PERIODS[kind]
    points = []
    for a, b, f in segs:
        periods = (b - a) * f / fs
        use = math.floor(periods - skip + 1e-9)
        if use < MIN_PERIODS:
            raise LogFormatError(
                f"{where}: too few periods at {f:g} Hz (time_s {log['time_s'][a]:.6g}): {periods:.3g} period(s)"
                + (f", of which the first {skip} are skipped for settling" if skip else "")
                + f"; the identification needs at least {MIN_PERIODS:g}"
                + (f" after them, so {skip + MIN_PERIODS:g} in all" if skip else "")
            )
        n = int(round(use * fs / f))
        k = np.arange(b - n, b)
        e = np.exp(-1j * TWO_PI * f / fs * (k - (b - n)))
        top, bottom = np.dot(num[b - n:b], e), np.dot(den[b - n:b], e)
        if bottom == 0:
            raise LogFormatError(f"{where}: the excitation ({den_col}) has no component at {f:g} Hz in its segment")
        r = sign * top / bottom
        points.append(Point(f, float(abs(r)), float(np.degrees(np.angle(r))), float(n * f / fs)))
    pause = None
    if kind == "torque" and torque_sigma is not None:
        pause = pause_oscillation(log, torque_sigma)
    return IdentificationResult(kind, tuple(points), pause)


def pause_oscillation(log: BenchLog, torque_sigma: float) -> PauseOscillation | None:
    """Amplitude and persistence of the measured torque in each pause between excitations (module docstring).

    Only pauses between two excitations count (not the lead-in before the first).
    None if the log has no such pause.
    """
    f = np.asarray(log["excitation_hz"], float)
    tau = np.asarray(log["tau_k"], float)
    segs = segments(f)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean((x - x.mean()) ** 2)))

    amp, keep = [], []
    for (_, b0, _), (a1, _, _) in zip(segs[:-1], segs[1:]):
        q = (a1 - b0) // 4
        if q < 2:
            continue
        amp.append(rms(tau[(b0 + a1) // 2:a1]))
        third, last = rms(tau[b0 + 2 * q:b0 + 3 * q]), rms(tau[b0 + 3 * q:a1])
        keep.append(last / third if third > 0 else (1.0 if last == 0 else math.inf))
    if not amp:
        return None
    thr = OSCILLATION_SIGMAS * torque_sigma
    r = np.asarray(amp)
    med, persist = float(np.median(r)), float(np.median(keep))
    return PauseOscillation(med, float(r.max()), float(np.mean(r > thr)), thr, persist,
                            med > thr and persist >= SUSTAINED_RATIO, len(amp))
