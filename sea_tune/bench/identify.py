"""Identification by the FFT ratio at the excitation frequencies, as the paper does (Section 4).

A log is cut into *segments*, the maximal runs of samples with the same
non-zero ``excitation_hz``. In each segment the response is the ratio of
the discrete Fourier coefficients, at exactly the excitation frequency, of
the measured torque and of the excitation:

* ``kind="torque"``: ``H = F[tau_k] / F[tau_d]``, output locked;
* ``kind="impedance"``: ``Z = -F[tau_k] / F[theta_dot]``.

**Settling.** Both skip the first :data:`SETTLE_PERIODS` (5) periods of each
segment, the loop's start-up transient (the paper uses the last 10 of 15
repetitions); the window is the largest whole number of periods after them
that ends with the segment, and must hold at least :data:`MIN_PERIODS`. (Over
the whole 15 periods the transient cost 4.9 % at a 22.7 Hz peak; skipped, 0.06 %.)

**The coefficient** at the excitation frequency is the least-squares fit of
``c + a cos + b sin`` to each signal over the window: over whole periods of
whole samples (the simulator snaps its frequencies so) it equals the DFT
coefficient; over a window that is not a whole number of samples it still has
no leakage from a pure sine or an offset.

**Only stepped sines are supported**: each sine's samples marked in
``excitation_hz`` with its constant frequency, 0 between sines. A log whose
marker changes within less than a period (a chirp or swept sine), or whose
excitation in a segment is not a sine at the marked frequency (the fit
explains less than :data:`SINE_FIT_MIN` of its variance: a multisine, a chirp
under one marker), is refused with a message, not identified at one frequency.

**Saturation.** Where the log has the commanded torque ``tau_m`` and the
motor's torque limit is known (``identify(torque_limit=...)``, ``sea-tune
identify --torque-limit``, or the log's ``# torque_limit:`` comment, which the
simulator writes), each point reports the fraction of its window's samples
with ``|tau_m|`` above the limit, and is *saturated* above
:data:`SATURATION_FRACTION` (1 %): its ratio describes the saturated loop, not
the linear one. A result with more than half its points saturated is
``mostly_saturated`` (the CLI exits 1). Without ``tau_m`` or a limit the
saturation is not assessed (``None``).

**Non-finite numbers** (a signal so large that its sums overflow) are errors
naming the column, never NaN points.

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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..units import TWO_PI
from .logs import BenchLog, LogFormatError, required_columns, sampling_error

__all__ = ["IdentificationResult", "PauseOscillation", "Point", "identify", "identify_file", "pause_oscillation",
           "segments"]

#: settling skipped at the start of each segment: SETTLE_PERIODS periods or SETTLE_S, whichever is longer, in whole
#: periods, but never so long that fewer than MIN_PERIODS remain (never shorter than SETTLE_PERIODS either)
SETTLE_PERIODS = 5
SETTLE_S = 0.15
MIN_PERIODS = 3.0
#: a point is saturated when more than this fraction of its window's samples command more than the limit
SATURATION_FRACTION = 0.01
#: the excitation must be a sine: the fit at its frequency explains at least this share of its variance
SINE_FIT_MIN = 0.9
#: the thresholds of :func:`pause_oscillation`: amplitude in units of the torque sensor's sigma, and persistence
OSCILLATION_SIGMAS = 10.0
SUSTAINED_RATIO = 0.75
#: the column of the commanded torque, which the saturation is measured on
COMMAND = "tau_m"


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
    saturation : float or None
        Fraction of the window's samples whose commanded torque exceeds the
        limit; None when not assessed (no ``tau_m`` or no limit).
    saturated : bool
        ``saturation > SATURATION_FRACTION``.
    """

    frequency_hz: float
    magnitude: float
    phase_deg: float
    periods: float
    saturation: float | None = None
    saturated: bool = False

    @property
    def value(self) -> complex:
        return self.magnitude * complex(math.cos(math.radians(self.phase_deg)), math.sin(math.radians(self.phase_deg)))

    def to_dict(self) -> dict[str, Any]:
        return {"frequency_hz": self.frequency_hz, "magnitude": self.magnitude, "phase_deg": self.phase_deg,
                "periods": self.periods, "saturation": self.saturation, "saturated": self.saturated}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Point:
        sat = d.get("saturation")
        return cls(float(d["frequency_hz"]), float(d["magnitude"]), float(d["phase_deg"]), float(d["periods"]),
                   None if sat is None else float(sat), bool(d.get("saturated", False)))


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
    torque_limit : float or None
        The motor torque limit the saturation was measured against, N m
        (``inf``: none); None when not assessed.
    """

    kind: str
    points: tuple[Point, ...]
    pause: PauseOscillation | None = None
    torque_limit: float | None = None

    @property
    def saturated_points(self) -> int:
        return sum(p.saturated for p in self.points)

    @property
    def mostly_saturated(self) -> bool:
        """More than half the points saturated: the result describes the saturated loop."""
        return 2 * self.saturated_points > len(self.points)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": [p.to_dict() for p in self.points],
                "pause_oscillation": None if self.pause is None else self.pause.to_dict(),
                "torque_limit_nm": self.torque_limit, "saturated_points": self.saturated_points,
                "mostly_saturated": self.mostly_saturated}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IdentificationResult:
        pause = d.get("pause_oscillation")
        lim = d.get("torque_limit_nm")
        return cls(d["kind"], tuple(Point.from_dict(p) for p in d["points"]),
                   None if pause is None else PauseOscillation.from_dict(pause), None if lim is None else float(lim))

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


def identify(log: BenchLog, kind: str, *, torque_sigma: float | None = None, torque_limit: float | None = None,
             where: str = "log") -> IdentificationResult:
    """H or Z at each excitation frequency of a log.

    Parameters
    ----------
    log : BenchLog
    kind : {"torque", "impedance"}
    torque_sigma : float, optional
        Torque-sensor noise sigma, N m: with it, a torque identification
        also measures the oscillation in its pauses (:func:`pause_oscillation`).
    torque_limit : float, optional
        Motor torque limit, N m, for the saturation of each point (default:
        the log's ``torque_limit`` meta entry; module docstring).
    where : str
        Name of the log, for messages.

    Raises
    ------
    LogFormatError
        Missing columns, non-finite values, non-uniform or gappy sampling, no
        excitation, a segment with too few periods, an excitation that is not
        a stepped sine, or a result that is not finite.
    """
    from .logs import CHUNK_ROWS

    cols = _columns(kind, list(log.columns), where)
    n = len(log)
    chunks = ({c: np.asarray(log[c], float)[a:a + CHUNK_ROWS] for c in cols} for a in range(0, max(n, 1), CHUNK_ROWS))
    return _run(chunks, kind, log.meta, torque_sigma, torque_limit, where, COMMAND in cols)


def identify_file(path: str | Path, kind: str, *, torque_sigma: float | None = None,
                  torque_limit: float | None = None) -> IdentificationResult:
    """:func:`identify` on a log file (CSV or ``.npz``), streamed in chunks (:func:`~.logs.open_log`)."""
    from .logs import open_log

    with open_log(path) as stream:
        cols = _columns(kind, stream.names, str(path))
        return _run(stream.chunks(cols), kind, stream.meta, torque_sigma, torque_limit, str(path), COMMAND in cols)


def _columns(kind: str, names: list[str], where: str) -> list[str]:
    """The columns an identification reads: ``kind``'s, and ``tau_m`` if there is one."""
    need = list(required_columns(kind))
    missing = [c for c in need if c not in names]
    if missing:
        hint = (" (only stepped sines marked by excitation_hz are supported, not chirp or multisine logs)"
                if "excitation_hz" in missing else "")
        raise LogFormatError(
            f"{where}: missing column(s) {', '.join(missing)} for --kind {kind}; "
            f"it needs {', '.join(need)} (see sea_tune.bench.logs for the format){hint}"
        )
    return need + ([COMMAND] if COMMAND in names else [])


def _limit(torque_limit: float | None, meta: Mapping[str, str], where: str) -> float | None:
    if torque_limit is not None:
        return float(torque_limit)
    text = meta.get("torque_limit")
    if text is None:
        return None
    try:
        lim = float(text)
    except ValueError:
        raise LogFormatError(f"{where}: the comment torque_limit: {text!r} is not a number of N m") from None
    if math.isnan(lim) or lim <= 0:
        raise LogFormatError(f"{where}: the comment torque_limit: {text!r} must be a positive number of N m or inf")
    return lim


def _run(chunks: Iterable[Mapping[str, np.ndarray]], kind: str, meta: Mapping[str, str], torque_sigma: float | None,
         torque_limit: float | None, where: str, has_command: bool) -> IdentificationResult:
    lim = _limit(torque_limit, meta, where)
    ident = _Identifier(kind, where, lim if has_command else None, torque_sigma)
    for c in chunks:
        ident.feed(c)
    return ident.finish()


class _Identifier:
    """The streaming state: the run of one ``excitation_hz`` value being read, and what was found so far.

    Each run (a segment, or a pause at 0) is kept until it ends, so memory is
    bounded by a chunk and the longest run, never by the log's length.
    """

    def __init__(self, kind: str, where: str, limit: float | None, sigma: float | None) -> None:
        self.kind, self.where, self.limit = kind, where, limit
        self.sigma = sigma if kind == "torque" else None
        self.den, self.sign = ("tau_d", 1.0) if kind == "torque" else ("theta_dot", -1.0)
        self.required = required_columns(kind)
        self.rows = 0
        self.step: float | None = None
        self.t_prev = 0.0
        self.run_f: float | None = None
        self.run_t0 = 0.0
        self.parts: list[dict[str, np.ndarray]] = []
        self.points: list[Point] = []
        self.pauses: list[tuple[float, float]] = []
        self.after_segment = False

    def feed(self, c: Mapping[str, np.ndarray]) -> None:
        """The next rows, by column."""
        t = c["time_s"]
        if t.size == 0:
            return
        for name in self.required:
            bad = np.nonzero(~np.isfinite(c[name]))[0]
            if bad.size:
                raise LogFormatError(f"{self.where}: column {name} is not a finite number at data row "
                                     f"{self.rows + int(bad[0]) + 1}")
        self._check_time(t)
        f = c["excitation_hz"]
        bounds = [0, *(np.nonzero(np.diff(f) != 0)[0] + 1).tolist(), t.size]
        for a, b in zip(bounds[:-1], bounds[1:]):
            v = float(f[a])
            if v != self.run_f:
                self._close(v)
                self.run_f, self.run_t0 = v, float(t[a])
            if v != 0 or self.sigma is not None:  # a pause is kept only to measure its oscillation
                self.parts.append({k: x[a:b] for k, x in c.items()} if v != 0 else {"tau_k": c["tau_k"][a:b]})
        self.rows += t.size

    def _check_time(self, t: np.ndarray) -> None:
        if self.step is None:
            if t.size < 3:
                raise LogFormatError(f"{self.where}: {t.size} sample(s); a log needs at least a few periods of each sine")
            self.step = float(np.median(np.diff(t)))
            msg = sampling_error(t, self.step, 0)
        else:
            msg = sampling_error(np.concatenate([[self.t_prev], t]), self.step, self.rows - 1)
        if msg:
            raise LogFormatError(f"{self.where}: {msg}")
        self.t_prev = float(t[-1])

    def _close(self, next_f: float | None) -> None:
        """End the current run; ``next_f``: the excitation that follows (None at the end of the log)."""
        if self.run_f is None:
            return
        parts, self.parts = self.parts, []
        if self.run_f != 0:
            cols = parts[0] if len(parts) == 1 else {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
            self.points.append(self._point(cols, self.run_f, next_f))
            self.after_segment = True
        elif self.after_segment and next_f and parts:  # a pause between two sines
            fig = _pause_figures(np.concatenate([p["tau_k"] for p in parts]), self.where, self.run_t0)
            if fig is not None:
                self.pauses.append(fig)

    def _point(self, cols: Mapping[str, np.ndarray], f: float, next_f: float | None) -> Point:
        fs = 1.0 / float(self.step)  # type: ignore[arg-type]
        where, t0 = self.where, self.run_t0
        if not 0 < f < fs / 2:
            raise LogFormatError(f"{where}: excitation_hz = {f:g} must lie between 0 and the Nyquist frequency {fs / 2:g} Hz")
        size = cols["tau_k"].size
        periods = size * f / fs
        if periods < 1:
            then = "ends" if next_f is None else f"changes to {next_f:g} Hz"
            raise LogFormatError(
                f"{where}: excitation_hz = {f:g} Hz at time_s {t0:.6g} {then} after {size} sample(s), less than one "
                "period: a chirp or swept-sine marker? identify supports stepped sines only (each sine's samples "
                "marked with its constant frequency, 0 between sines); chirp and multisine logs are not supported"
            )
        skip = max(SETTLE_PERIODS, min(math.ceil(SETTLE_S * f - 1e-9), math.floor(periods + 1e-9) - MIN_PERIODS))
        use = math.floor(periods - skip + 1e-9)
        if use < MIN_PERIODS:
            raise LogFormatError(
                f"{where}: too few periods at {f:g} Hz (time_s {t0:.6g}): {periods:.3g} period(s), of which the "
                f"first {SETTLE_PERIODS} are skipped for settling; the identification needs at least {MIN_PERIODS:g} "
                f"after them, so {SETTLE_PERIODS + MIN_PERIODS:g} in all"
            )
        n = min(int(round(use * fs / f)), size)
        ph = TWO_PI * f / fs * np.arange(size - n, size)
        ramp = np.linspace(-1.0, 1.0, n)
        basis = np.column_stack([np.cos(ph), np.sin(ph), np.ones(n), ramp])
        ys = np.column_stack([cols["tau_k"][size - n:], cols[self.den][size - n:]])
        with np.errstate(all="ignore"):
            coef = np.linalg.solve(basis.T @ basis, basis.T @ ys)
            top, bottom = complex(coef[0, 0], -coef[1, 0]), complex(coef[0, 1], -coef[1, 1])
            r = self.sign * top / bottom if bottom != 0 else complex("nan")
            resid = ys[:, 1] - basis @ coef[:, 1]
            spread = float(np.sum((ys[:, 1] - ys[:, 1].mean()) ** 2))
            fit = 1.0 - float(np.sum(resid**2)) / spread if spread > 0 else 0.0
        for name, x in (("tau_k", top), (self.den, bottom)):
            if not (math.isfinite(x.real) and math.isfinite(x.imag)):
                big = float(np.max(np.abs(cols[name])))
                raise LogFormatError(f"{where}: {name} at {f:g} Hz (time_s {t0:.6g}) reaches {big:.3g}, too large for "
                                     "the identification's sums to stay finite; check the log's units")
        if bottom == 0:
            raise LogFormatError(f"{where}: the excitation ({self.den}) has no component at {f:g} Hz in its segment")
        if fit < SINE_FIT_MIN:
            raise LogFormatError(
                f"{where}: {self.den} at {f:g} Hz (time_s {t0:.6g}) is not a sine at that frequency (the fit explains "
                f"{100 * fit:.0f} % of its variance, under {100 * SINE_FIT_MIN:g} %): a multisine or a chirp? identify "
                "supports stepped sines only, each marked with its frequency in excitation_hz"
            )
        sat = None
        if self.limit is not None:
            sat = float(np.mean(np.abs(cols[COMMAND][size - n:]) > self.limit)) if math.isfinite(self.limit) else 0.0
        return Point(f, float(abs(r)), float(np.degrees(np.angle(r))), float(n * f / fs), sat,
                     sat is not None and sat > SATURATION_FRACTION)

    def finish(self) -> IdentificationResult:
        self._close(None)
        if self.step is None:
            raise LogFormatError(f"{self.where}: 0 sample(s); a log needs at least a few periods of each sine")
        if not self.points:
            raise LogFormatError(f"{self.where}: excitation_hz is 0 everywhere; mark each sine's samples with its frequency in Hz")
        pause = None if self.sigma is None else _summarise_pauses(self.pauses, self.sigma)
        return IdentificationResult(self.kind, tuple(self.points), pause, self.limit)


def _rms(x: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def _pause_figures(tau: np.ndarray, where: str, t0: float) -> tuple[float, float] | None:
    """Amplitude and persistence of one pause's torque (module docstring); None if too short."""
    m = tau.size
    q = m // 4
    if q < 2:
        return None
    amp = _rms(tau[m // 2:])
    third, last = _rms(tau[2 * q:3 * q]), _rms(tau[3 * q:])
    if not (math.isfinite(amp) and math.isfinite(third) and math.isfinite(last)):
        raise LogFormatError(f"{where}: tau_k in the pause from time_s {t0:.6g} is too large for a finite RMS "
                             f"(|tau_k| up to {float(np.max(np.abs(tau))):.3g}); check the log's units")
    return amp, (last / third if third > 0 else (1.0 if last == 0 else math.inf))


def _summarise_pauses(figs: list[tuple[float, float]], torque_sigma: float) -> PauseOscillation | None:
    if not figs:
        return None
    thr = OSCILLATION_SIGMAS * torque_sigma
    r = np.asarray([a for a, _ in figs])
    med, persist = float(np.median(r)), float(np.median([k for _, k in figs]))
    return PauseOscillation(med, float(r.max()), float(np.mean(r > thr)), thr, persist,
                            med > thr and persist >= SUSTAINED_RATIO, len(figs))


def pause_oscillation(log: BenchLog, torque_sigma: float) -> PauseOscillation | None:
    """Amplitude and persistence of the measured torque in each pause between excitations (module docstring).

    Only pauses between two excitations count (not the lead-in before the first).
    None if the log has no such pause.
    """
    tau = np.asarray(log["tau_k"], float)
    segs = segments(log["excitation_hz"])
    figs = [_pause_figures(tau[b0:a1], "log", float(log["time_s"][b0]) if b0 < tau.size else 0.0)
            for (_, b0, _), (a1, _, _) in zip(segs[:-1], segs[1:])]
    return _summarise_pauses([x for x in figs if x is not None], torque_sigma)
