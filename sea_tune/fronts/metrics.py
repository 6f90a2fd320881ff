"""The metrics of a trade-off front: one name each, for the API, the CLI and the JSON.

=========================  =========  ======  ===================================================
name                       unit       better  what
=========================  =========  ======  ===================================================
``impedance_db``           dB         lower   the tuner's objective: mean 20 log10 |Z| over the
                                              impedance band (re 1 N m s/rad)
``noise_rms``              N m        lower   total RMS noise torque of all the controller's
                                              sensors together (independent noises: the root
                                              sum of squares of the per-sensor RMS)
``noise_asd_peak:SENSOR``  N m        lower   peak noise ASD of one sensor
``bandwidth_hz``           Hz         higher  -3 dB torque bandwidth
``peak_db``                dB         lower   resonance peak of the torque transfer
``tracking_error``         1          lower   max |1 - H| from 0 to the spec's tracking band
``delay_margin_ms``        ms         higher  extra delay before instability (the
                                              implementation model's tuner can bound it)
``overshoot_pct``          %          lower   the torque step's overshoot (the implementation
                                              model's tuner bounds it, proved)
``settling_time_ms``       ms         lower   the torque step's settling time (the spec's
                                              settling band, 2 % by default; likewise)
=========================  =========  ======  ===================================================

Each value is read from a :class:`~sea_tune.tuning.result.TuneResult` (its
report), on the problem's model, by :func:`report_metrics`; :data:`BOUNDS`
names the tuner's bound that a front sweeps for each.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.metrics import total_noise_rms
from ..errors import ParameterError
from ..model.plant import SENSORS
from ..units import TWO_PI

#: how the tuner bounds each metric (the epsilon-constraint's handle); None: the tuner's objective
BOUNDS = {
    "impedance_db": None,
    "noise_rms": "noise_rms_max",
    "noise_asd_peak": "noise_asd_max",
    "bandwidth_hz": "bandwidth_hz",
    "peak_db": "resonance_peak_db",
    "tracking_error": "tracking_error_max",
    "delay_margin_ms": "delay_margin_ms",
    "overshoot_pct": "overshoot_pct",
    "settling_time_ms": "settling_time_ms",
}


@dataclass(frozen=True)
class Metric:
    """One metric of a front.

    Attributes
    ----------
    name : str
        As written on the command line, e.g. ``"noise_asd_peak:torque"``.
    unit : str
    better : {"lower", "higher"}
    label : str
        Axis label with the unit.
    sensor : str or None
        The sensor of ``noise_asd_peak``.
    """

    name: str
    unit: str
    better: str
    label: str
    sensor: str | None = None

    @property
    def kind(self) -> str:
        """The name without the sensor: a key of :data:`BOUNDS`."""
        return self.name.split(":", 1)[0]

    @property
    def bound(self) -> str | None:
        """The spec field that bounds this metric (None for the objective)."""
        return BOUNDS[self.kind]

    @property
    def sign(self) -> float:
        """+1 for lower-is-better, -1 for higher-is-better: ``sign * value`` is minimised."""
        return 1.0 if self.better == "lower" else -1.0


_BASE = {
    "impedance_db": ("dB", "lower", "mean |Z| over the impedance band (dB re 1 N m s/rad)"),
    "noise_rms": ("N m", "lower", "total noise torque RMS (N m)"),
    "bandwidth_hz": ("Hz", "higher", "torque bandwidth (Hz)"),
    "peak_db": ("dB", "lower", "resonance peak (dB)"),
    "tracking_error": ("", "lower", "tracking error max |1 - H| (-)"),
    "delay_margin_ms": ("ms", "higher", "delay margin (ms)"),
    "overshoot_pct": ("%", "lower", "torque step overshoot (%)"),
    "settling_time_ms": ("ms", "lower", "torque step settling time (ms)"),
}

#: every axis metric's name (``noise_asd_peak`` takes ``:SENSOR``)
METRIC_NAMES: tuple[str, ...] = (*_BASE, *(f"noise_asd_peak:{s}" for s in SENSORS))
#: the step's figures among the metrics (read from the report's ``step``; implementation model only as axes)
POINT_METRICS = ("overshoot_pct", "settling_time_ms")


def get_metric(name: str, field: str = "metric") -> Metric:
    """The :class:`Metric` of ``name``; a :class:`~sea_tune.errors.ParameterError` lists the valid names.

    Parameters
    ----------
    name : str
    field : str
        How the message names the setting (``"--x"``).
    """
    if not isinstance(name, str):
        raise ParameterError(f"{field} must be a metric name such as 'noise_rms', got {name!r}")
    if name in _BASE:
        unit, better, label = _BASE[name]
        return Metric(name, unit, better, label)
    kind, _, sensor = name.partition(":")
    if kind == "noise_asd_peak" and sensor in SENSORS:
        return Metric(name, "N m", "lower", f"{sensor} noise ASD peak (N m)", sensor)
    raise ParameterError(f"{field}: unknown metric {name!r}; the metrics are {', '.join(METRIC_NAMES)}")


def tracking_error(loop: Any, band_hz: float, n: int = 400) -> float:
    """``max |1 - H(jw)|`` from 0 to ``band_hz`` (Hz), on a log grid from 1e-4 of it, and at 0."""
    f = np.concatenate([[0.0], np.logspace(math.log10(band_hz) - 4, math.log10(band_hz), n)])
    return float(np.max(np.abs(1.0 - loop.H(TWO_PI * f))))


def report_metrics(rep: Any, objective_parts: Mapping[str, float] | None) -> dict[str, float]:
    """Every metric but ``tracking_error`` from a :class:`~sea_tune.analysis.summary.LoopSummary`, the step's included.

    ``impedance_db`` is the tuner's objective part when there is one (the same
    figure as the report's on the default impedance band).
    """
    imp = (objective_parts or {}).get("impedance_db", rep.impedance_db_mean)  # the mean (a max_db objective has none)
    out = {
        "impedance_db": float(imp),
        "noise_rms": total_noise_rms(rep.noise_rms),
        "bandwidth_hz": float(rep.bandwidth_hz),
        "peak_db": float(rep.resonance_peak_db),
        "delay_margin_ms": float(rep.margins.get("delay_ms", math.nan)),
    }
    step = getattr(rep, "step", None) or {}
    for k in POINT_METRICS:  # the step's figures (None in JSON for an unstable loop; absent from older results)
        x = step.get(k)
        out[k] = math.nan if x is None else float(x)
    for s, pk in rep.noise_asd_peak.items():
        out[f"noise_asd_peak:{s}"] = float(pk["asd"])
    return out
