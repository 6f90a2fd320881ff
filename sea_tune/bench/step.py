"""A torque step on the bench (``sea-tune simulate step``): the output locked, ``tau_d`` stepped, the step figures.

The run holds ``tau_d = 0`` for ``pause_s``, then steps it to ``amplitude_nm``
for ``duration_s``. The figures (:func:`~sea_tune.analysis.step.sampled_step_info`)
are those of the analysis (:meth:`Loop.step_info <sea_tune.analysis.loops.Loop.step_info>`),
read off the log of the true spring torque at the controller's samples, per
N m of step, with the final value the mean over the last tenth of the run. With
``--linear`` the bench runs the loop the analysis describes, so its samples are
the analysis' step response at the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as v
from ..analysis.step import StepInfo, sampled_step_info
from .logs import BenchLog

__all__ = ["StepResult", "TorqueStep", "step_metrics"]


@dataclass(frozen=True)
class TorqueStep:
    """Protocol of the step run: amplitude (N m), its duration and the pause before it (s)."""

    amplitude_nm: float = 10.0
    duration_s: float = 3.0
    pause_s: float = 0.1

    def __post_init__(self) -> None:
        v.positive("step.amplitude_nm", self.amplitude_nm, limit="bench_torque")
        v.positive("step.duration_s", self.duration_s)
        v.nonnegative("step.pause_s", self.pause_s)

    def signals(self, fs: float) -> tuple[np.ndarray, np.ndarray]:
        """``tau_d`` at each controller sample, and the excitation column of the log (0: a step has no frequency)."""
        pause, n = int(round(self.pause_s * fs)), int(round(self.duration_s * fs))
        tau_d = np.concatenate([np.zeros(pause), np.full(n, float(self.amplitude_nm))])
        return tau_d, np.zeros(tau_d.size)

    def to_dict(self) -> dict[str, Any]:
        return {"amplitude_nm": self.amplitude_nm, "duration_s": self.duration_s, "pause_s": self.pause_s}


@dataclass(frozen=True)
class StepResult:
    """The step run's figures (per N m of step) and how much of it saturated the motor.

    ``saturation`` is the fraction of the step's samples whose commanded torque exceeds the torque limit.
    """

    protocol: TorqueStep
    figures: StepInfo
    saturation: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"protocol": self.protocol.to_dict(), "step": self.figures.to_dict(), "saturation": self.saturation}


def step_metrics(log: BenchLog, proto: TorqueStep, fs: float, torque_limit: float = math.inf,
                 settling_band: float = 0.02) -> StepResult:
    """The figures of a step run's log (true spring torque at the samples, from the step on)."""
    start = int(round(proto.pause_s * fs))
    y = np.asarray(log["tau_k_true"], float)[start:] / proto.amplitude_nm
    t = np.arange(y.size) / fs
    final = float(np.mean(y[-max(1, y.size // 10):]))
    sat = None
    if "tau_m" in log.columns and math.isfinite(torque_limit):
        sat = float(np.mean(np.abs(np.asarray(log["tau_m"], float)[start:]) > torque_limit))
    return StepResult(proto, sampled_step_info(t, y, final, settling_band), sat)
