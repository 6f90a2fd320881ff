"""The step-response targets of a spec as constraints on time grids: overshoot, settling time and rise time.

Each is a :class:`~sea_tune.tuning.constraints.Constraint` of
:data:`~sea_tune.tuning.constraints.STEP_KINDS` whose grid is a set of times
(s) of the torque's response to a unit step of ``tau_d`` on the nominal
loop, sampled or ideal (posed in the NLP by :mod:`sea_tune.tuning.backends.ipopt.step_terms`,
proved by :mod:`sea_tune.tuning.verify_step`). On the sampled loop the knots
of the grid are the samples; on the ideal loop they are
:data:`IDEAL_PEAK_KNOTS` a reference peak time (its recursion is exact at any
spacing, so there is no sub-grid).

**The horizon.** The overshoot's grid holds every sample up to the
reference design's 2 % settling time or :data:`HORIZON_PEAKS` times its
peak time, whichever comes first (at most :data:`MAX_KNOTS` samples; past
:data:`SUB_PEAKS` peak times every :data:`TAIL_STRIDE`-th), and
:data:`SUBGRID` points inside each sampling interval up to :data:`SUB_PEAKS`
peak times, where the response moves fast enough for its inter-sample
maximum to matter. (Every sample to the settling time was tried first: on
the default cascaded PID that is 1230 samples, and IPOPT's iterations cost
five times as much for no better answer.) What lies
beyond the grid is the proof's (its tail bound from the loop's contraction),
and where the proof finds a violation the violating times join the grid (the
cutting planes, in time).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..model.problem import Problem
from .constraints import Constraint, ConstraintKind
from .spec import TuneSpec

#: the longest grid the NLP poses, samples (the recursion is this deep)
MAX_KNOTS = 1500
#: the samples reach at most this many of the reference's peak times (or its settling time, if sooner)
HORIZON_PEAKS = 10.0
#: the sub-grid reaches this many of the reference's peak times
SUB_PEAKS = 2.5
#: points inside each sampling interval of the sub-grid
SUBGRID = 3
#: past the sub-grid, every this many samples (the tail is slow; the proof and the cuts see every one)
TAIL_STRIDE = 3
#: the rise-time target: the response reaches this fraction of its final value by then
RISE_LEVEL = 0.9
#: the ideal loop's knots per reference peak time: the excess between knots is then about
#: (pi / 60)^2 / 2 = 1.4e-3 of the overshoot, inside ``TOLERANCES.step_margin`` for any overshoot below 35 %
IDEAL_PEAK_KNOTS = 30


def _dead_time_ms(problem: Problem) -> float:
    """Until the first held command reaches the plant the torque is 0: no target can be met before it, ms
    (0 on the ideal loop, whose torque responds at once)."""
    impl = problem.implementation
    return 0.0 if impl is None else 1e3 * impl.period_s * (impl.delay_samples + 1)


def _check_reachable(spec: TuneSpec, problem: Problem, knot_s: float) -> None:
    dead = _dead_time_ms(problem)
    longest = 1e3 * MAX_KNOTS * knot_s
    for name in ("settling_time_ms", "rise_time_ms"):
        t = getattr(spec, name)
        if t is not None and problem.implementation is not None and t <= dead:
            raise ParameterError(f"tune.{name} = {t:g} ms is unreachable: the torque cannot respond before "
                                 f"{dead:g} ms (the delay and one sample); give a longer time")
        if t is not None and t > longest:
            raise ParameterError(f"tune.{name} = {t:g} ms is beyond the longest step response the tuner poses "
                                 f"({longest:.4g} ms, {MAX_KNOTS} {'samples' if problem.implementation else 'knots'}); "
                                 "give a shorter time")


def reference_misses(spec: TuneSpec, ref_loop: Any) -> list[str]:
    """The spec's step targets that the reference loop ``ref_loop`` misses, in words (float figures; empty if none).

    The default noise budgets are the reference's own peaks, and in a robust solve its |Z| bounds the tuned one
    (``impedance_excess_db``), so that the reference is a feasible point of the default spec. Where the reference
    itself misses an explicit step target it is not, and damping the step costs noise and impedance, so
    :func:`~sea_tune.tuning.formulation.resolve` lifts both; the user's ``noise_asd_max`` and
    ``impedance_excess_db`` still hold.
    """
    if spec.overshoot_pct is None and spec.settling_time_ms is None and spec.rise_time_ms is None:
        return []
    info = ref_loop.step_info(spec.settling_band)
    out = []
    if spec.overshoot_pct is not None and not info.overshoot_pct <= spec.overshoot_pct:
        out.append(f"it overshoots {info.overshoot_pct:.3g} % > {spec.overshoot_pct:g} %")
    if spec.settling_time_ms is not None and not info.settling_time_ms <= spec.settling_time_ms:
        out.append(f"it settles in {info.settling_time_ms:.3g} ms > {spec.settling_time_ms:g} ms")
    if spec.rise_time_ms is not None:  # as the constraint has it: y(t) >= RISE_LEVEL y_ss at the time (from 0)
        sys = ref_loop.step_system
        level = float(sys.response(np.array([1e-3 * spec.rise_time_ms]))[0]) / sys.dc_gain
        if not level >= RISE_LEVEL:
            out.append(f"it reaches {100 * level:.3g} % of its final value by {spec.rise_time_ms:g} ms, "
                       f"not {100 * RISE_LEVEL:g} %")
    return out


def step_constraints(spec: TuneSpec, problem: Problem, ref_loop: Any, sampled: bool) -> list[Constraint]:
    """The spec's step targets as constraints, their time grids chosen from the reference loop ``ref_loop``."""
    if spec.overshoot_pct is None and spec.settling_time_ms is None and spec.rise_time_ms is None:
        return []
    info = ref_loop.step_info(spec.settling_band)
    T = _knot_s(problem, ref_loop, info, spec)
    _check_reachable(spec, problem, T)
    peak_s = 1e-3 * info.peak_time_ms if math.isfinite(info.peak_time_ms) else 50 * T
    settle_s = 1e-3 * info.settling_time_ms if math.isfinite(info.settling_time_ms) else MAX_KNOTS * T
    n_all = int(min(math.ceil(settle_s / T), math.ceil(HORIZON_PEAKS * peak_s / T), MAX_KNOTS))
    n_sub = int(min(math.ceil(SUB_PEAKS * peak_s / T), n_all))
    out = []
    if spec.overshoot_pct is not None:
        samples = T * np.concatenate([np.arange(1, n_sub + 1), np.arange(n_sub + TAIL_STRIDE, n_all + 1, TAIL_STRIDE)])
        inner = T * (np.arange(n_sub)[:, None] + np.arange(1, SUBGRID + 1)[None, :] / (SUBGRID + 1)).ravel() if sampled else []
        times = tuple(float(t) for t in np.unique(np.concatenate([samples, inner])))
        out.append(Constraint(ConstraintKind.STEP_OVERSHOOT, f"torque step overshoot <= {spec.overshoot_pct:g} % (proved, nominal loop)",
                              "", "", 1.0 + spec.overshoot_pct / 100.0, "<=", 0.0, 0.0, times_s=times, knot_s=T))
    if spec.settling_time_ms is not None:
        k0 = math.ceil(1e-3 * spec.settling_time_ms / T - 1e-9)
        k1 = min(max(n_all, 2 * k0), MAX_KNOTS)
        ts = 1e-3 * spec.settling_time_ms  # the first time, then every sample from it on
        times = tuple(float(t) for t in np.unique(np.concatenate([[ts], T * np.arange(k0, max(k1, k0) + 1)])) if t >= ts)
        words = f"torque step within {100 * spec.settling_band:g} % of its final value from {spec.settling_time_ms:g} ms on (proved)"
        out.append(Constraint(ConstraintKind.STEP_SETTLING, words, "", "", spec.settling_band, "<=", 0.0, 0.0, times_s=times, knot_s=T))
    if spec.rise_time_ms is not None:
        words = f"torque step at {100 * RISE_LEVEL:g} % of its final value by {spec.rise_time_ms:g} ms (proved)"
        out.append(Constraint(ConstraintKind.STEP_RISE, words, "", "", RISE_LEVEL, ">=", 0.0, 0.0,
                              times_s=(1e-3 * spec.rise_time_ms,), knot_s=T))
    return out


def _knot_s(problem: Problem, ref_loop: Any, info: Any, spec: TuneSpec) -> float:
    """The knot spacing of the step grids, s: the sampling period, or on the ideal loop
    :data:`IDEAL_PEAK_KNOTS` a reference peak time (a tenth of its 10-90 % rise time where it does not overshoot),
    widened so that a settling or rise target lies within nine tenths of :data:`MAX_KNOTS` knots."""
    if problem.implementation is not None:
        return problem.implementation.period_s
    if info.overshoot_pct > 0 and math.isfinite(info.peak_time_ms) and info.peak_time_ms > 0:
        h = 1e-3 * info.peak_time_ms / IDEAL_PEAK_KNOTS
    elif math.isfinite(info.rise_time_ms) and info.rise_time_ms > 0:
        h = 1e-4 * info.rise_time_ms
    else:
        h = float(ref_loop.step_system.h)
    asked = [t for t in (spec.settling_time_ms, spec.rise_time_ms) if t is not None]
    return max([h] + [1e-3 * t / (0.9 * MAX_KNOTS) for t in asked])
