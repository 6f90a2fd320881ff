"""Small validators shared by the dataclasses and the problem-file reader, and the one table of limits.

:data:`LIMITS` bounds every physical quantity a problem file or a spec can
give. The ranges are generous (they span actuators from a watch motor to an
excavator arm) but finite, so that the arithmetic downstream (squares of
frequencies, products of gains, exact rationals from floats) neither
overflows nor underflows; a value outside is rejected up front with the
limit named, instead of a crash or a silent inf later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any

from .errors import ParameterError


@dataclass(frozen=True)
class Limit:
    """The supported range of one quantity, ``low <= value <= high`` (a low of 0 admits 0)."""

    low: float
    high: float
    unit: str
    what: str

    def text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.low:g}{unit} to {self.high:g}{unit}"


#: The supported range of each quantity, by name; the messages quote it.
LIMITS: dict[str, Limit] = {
    "inertia": Limit(1e-9, 1e6, "kg m^2", "inertia"),
    "damping": Limit(1e-9, 1e9, "N m s/rad", "damping"),
    "stiffness": Limit(1e-3, 1e9, "N m/rad", "stiffness"),
    "frequency": Limit(1e-3, 1e6, "Hz", "frequency"),
    "bandwidth_ratio": Limit(1e-4, 1e4, "", "target-bandwidth to natural-frequency ratio"),
    "damping_ratio": Limit(1e-3, 100.0, "", "damping ratio"),
    "sigma": Limit(1e-12, 1e6, "", "sensor noise standard deviation"),
    "gain": Limit(1e-12, 1e12, "", "controller gain"),
    "impedance": Limit(0.0, 1e9, "N m s/rad", "impedance"),
    "torque_asd": Limit(1e-12, 1e6, "N m", "noise-torque ASD"),
    "torque_rms": Limit(1e-12, 1e6, "N m", "noise-torque RMS"),
    "peak_db": Limit(0.0, 200.0, "dB", "resonance peak"),
    "excess_db": Limit(-60.0, 60.0, "dB", "impedance excess over the reference"),
    "overshoot_pct": Limit(1e-6, 1000.0, "%", "step overshoot"),
    "step_time_ms": Limit(1e-3, 1e6, "ms", "step-response time"),
    "weight": Limit(0.0, 1e6, "", "weight"),
    "tracking_error": Limit(1e-9, 1e6, "", "tracking error |1 - H|"),
    "rtol": Limit(0.0, 0.5, "", "relative tolerance"),
    # sizes of the tuning problem: beyond these a solve takes hours, not a better answer
    "grid_per_decade": Limit(2, 1000, "", "grid density"),
    "multistart": Limit(1, 1000, "", "number of starts"),
    "max_cuts": Limit(0, 100, "", "number of cutting-plane rounds"),
    # the exact discrete-time tests grow with the delay: 400 samples take 15 s for one PD loop, 1000 three minutes
    "delay_samples": Limit(0, 100, "samples", "loop delay"),
    "response_points": Limit(2, 100000, "", "number of response frequencies"),
    # [bench]: the rig's magnitudes (bounded so that a run stays finite) and its sizes
    "bench_substeps": Limit(1, 1000, "", "number of plant sub-steps per sample"),
    "bench_torque": Limit(1e-9, 1e6, "N m", "bench torque"),
    "bench_velocity": Limit(1e-9, 1e6, "rad/s", "bench velocity"),
    "bench_cycles": Limit(1e-3, 1e7, "", "number of cogging periods per revolution"),
    "bench_counts": Limit(0, 2**40, "", "number of encoder counts per revolution"),
    "bench_angle": Limit(-1e3, 1e3, "rad", "end-stop angle"),
    # sizes the command line sets: each is work (a solve, a plant, a process) multiplied, so bound it
    "front_points": Limit(2, 1000, "", "number of points per front"),
    "robust_samples": Limit(0, 10000, "", "number of sampled plants"),
    "workers": Limit(1, 64, "", "number of worker processes"),
    "scenario_values": Limit(1, 16, "", "number of values of one tune.scenarios key"),
    "scenario_corners": Limit(1, 64, "", "number of scenario corners (the product over the keys)"),
    # the files a user gives (problem, gains): read whole, so bounded in size and in nesting
    "input_bytes": Limit(0, 1 << 20, "bytes", "input file size"),
    "nesting_depth": Limit(0, 32, "levels", "nesting depth of tables and lists"),
}


def max_workers() -> int:
    """The most worker processes ``--workers`` takes: 4 per CPU, at most ``LIMITS["workers"].high``."""
    import os

    return int(min(LIMITS["workers"].high, 4 * (os.cpu_count() or 1)))


def count(field: str, value: Any, limit: str, *, high: float | None = None) -> int:
    """Return ``value`` as a whole number within ``LIMITS[limit]`` (and at most ``high``), or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParameterError(f"{field} must be a whole number, got {type(value).__name__} {value!r}")
    lim = LIMITS[limit]
    top = lim.high if high is None else min(lim.high, high)
    if not lim.low <= value <= top:
        fix = f"give at most {top:g}" if value > top else f"give at least {lim.low:g}"
        raise ParameterError(
            f"{field} = {value} is outside the supported {lim.what}, {lim.low:g} to {top:g} "
            f"(limit {limit!r} of sea_tune._validate.LIMITS); {fix}"
        )
    return value


def within(field: str, value: float, limit: str) -> float:
    """Return ``value`` if it lies in ``LIMITS[limit]``, else raise naming ``field`` and the range."""
    lim = LIMITS[limit]
    if not lim.low <= value <= lim.high:
        side = "above" if value > lim.high else "below"
        raise ParameterError(
            f"{field} = {value:g} is {side} the supported {lim.what} range, {lim.text()} "
            f"(limit {limit!r} of sea_tune._validate.LIMITS); give a physical value"
        )
    return value


def real(field: str, value: Any, fix: str = "", *, limit: str | None = None) -> float:
    """Return ``value`` as a finite float, or raise naming ``field``.

    Booleans and strings are rejected even though Python could coerce them.
    With ``limit``, the value must also lie in ``LIMITS[limit]``.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(
            f"{field} must be a number, got {type(value).__name__} {value!r}"
            + (f"; {fix}" if fix else "")
        )
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        v = math.inf if value > 0 else -math.inf
    if not math.isfinite(v):
        raise ParameterError(f"{field} must be finite, got {v!r}" + (f"; {fix}" if fix else ""))
    return v if limit is None else within(field, v, limit)


def positive(field: str, value: Any, fix: str = "", *, limit: str | None = None) -> float:
    """Return ``value`` as a finite float > 0, or raise naming ``field`` (and ``limit``, see :func:`real`)."""
    v = real(field, value, fix)
    if v <= 0:
        raise ParameterError(
            f"{field} must be positive, got {v!r}" + (f"; {fix}" if fix else "")
        )
    return v if limit is None else within(field, v, limit)


def nonnegative(field: str, value: Any, fix: str = "", *, limit: str | None = None) -> float:
    """Return ``value`` as a finite float >= 0, or raise naming ``field`` (and ``limit``, see :func:`real`)."""
    v = real(field, value, fix)
    if v < 0:
        raise ParameterError(
            f"{field} must be non-negative, got {v!r}" + (f"; {fix}" if fix else "")
        )
    return v if limit is None or v == 0 else within(field, v, limit)


def band(field: str, value: Any, *, allow_zero_low: bool = False, limit: str = "frequency") -> tuple[float, float]:
    """Return a frequency band ``[low, high]`` in Hz with ``0 <= low < high``, both ends within ``limit``."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ParameterError(f"{field} must be a list [low, high] in Hz, got {value!r}")
    lo = (nonnegative if allow_zero_low else positive)(f"{field}[0]", value[0], limit=limit)
    hi = positive(f"{field}[1]", value[1], limit=limit)
    if not lo < hi:
        raise ParameterError(f"{field} must have low < high, got {list(value)!r}")
    return lo, hi
