"""Step responses of a loop: torque to a unit step of ``tau_d``, continuous in time, and their figures.

Both models reduce to one form, a :class:`StepSystem`: a recursion on *knots*
``t_k = k h``,

    X_{k+1} = M X_k + v,    X_0 = 0,

and, between knots, a continuous part that evolves exactly under a held input:
``xa' = Ac xa + Bc u`` with ``xa = P X_k`` at the knot and ``u = F X_k + g``
held, and the torque ``y = Cc xa + Dc u``. So on ``[t_k, t_k + h]``

    y(t_k + s) = Cc (E(s) P + G(s) F) X_k + Cc G(s) g + Dc (F X_k + g),

with ``E(s) = exp(Ac s)`` and ``G(s) = int_0^s exp(Ac r) dr Bc``, one matrix
exponential of the augmented matrix ``[[Ac, Bc], [0, 0]] s``.

* The ideal continuous loop (:mod:`.step_systems`): the whole closed loop is
  the continuous part, its input the constant step (``F = 0``, ``g = 1``); the
  recursion is its exact discretisation, so the response is exact at every
  time, not an integration.
* The sampled loop: the continuous part is the plant with its output locked,
  its input the held, delayed motor command; ``X`` is the plant, the
  controller's states and the delay line at the samples.

The figures (:class:`StepInfo`) are named after python-control's
``step_info`` (RiseTime 10-90 %, SettlingTime, Overshoot, Undershoot, Peak,
PeakTime, SteadyStateValue), with their units in the names. They come from
the knots and a sub-grid of every interval, refined by Newton steps on the
explicit inter-knot response; they are figures, not proofs
(:mod:`sea_tune.analysis.step_proof` proves a bound).

The matrix exponential is :func:`expm` (scaling and squaring of a Taylor
polynomial, numpy only): ``scipy.linalg`` costs 0.15 s to import, most of
what the step figures may add to ``sea-tune analyze``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .. import _validate as v
from .._io import json_safe
from ..errors import ParameterError

__all__ = ["StepInfo", "StepMethods", "StepResponse", "StepSystem", "check_settling_band", "expm", "sampled_step_info",
           "step_info_of"]

#: sub-grid points per knot interval for the figures (then refined by Newton steps)
SUBGRID = 16
#: the state must decay by this factor over the horizon (from the spectral radius of M)
DECAY = 1e-10
#: knots at most in one horizon
MAX_KNOTS = 60000
#: knots per block of the vectorised recursion
BLOCK = 128


def check_settling_band(value: Any, field: str = "settling_band") -> float:
    """``value`` as a float in the open interval (0, 1), or a :class:`ParameterError` naming ``field``."""
    x = v.real(field, value, "a fraction of the final value in (0, 1), e.g. 0.02 for 2 %")
    if not 0.0 < x < 1.0:
        raise ParameterError(f"{field} must lie in (0, 1), a fraction of the final value (0.02 is 2 %), got {x!r}")
    return x


def expm(a: np.ndarray) -> np.ndarray:
    """``exp(a)`` of a small real square matrix: scaling and squaring of an 18-term Taylor polynomial.

    With ``||a / 2^s||_1 <= 1/2`` the truncation is below ``2^-19 / 19!``, far under the rounding,
    so this agrees with ``scipy.linalg.expm`` to rounding (tested) without importing scipy.
    A stack ``(m, n, n)`` gives the stack of exponentials, each scaled by its own norm: the same
    figures as one call per matrix, in one batched product per term.
    """
    a = np.asarray(a, float)
    if a.ndim == 3:
        return _expm_stack(a)
    nrm = float(np.abs(a).sum(axis=0).max()) if a.size else 0.0
    s = max(0, math.ceil(math.log2(nrm / 0.5))) if nrm > 0.5 else 0
    b = a / 2.0**s
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for i in range(1, 19):
        term = term @ b / i
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def _expm_stack(a: np.ndarray) -> np.ndarray:
    """:func:`expm` of each matrix of the stack ``a``, grouped by the number of squarings it takes."""
    nrm = np.abs(a).sum(axis=1).max(axis=1) if a.size else np.zeros(a.shape[0])
    squarings = np.array([max(0, math.ceil(math.log2(x / 0.5))) if x > 0.5 else 0 for x in nrm], int)
    out = np.empty_like(a)
    for s in np.unique(squarings):
        idx = np.flatnonzero(squarings == s)
        b = a[idx] / 2.0 ** int(s)
        term = np.broadcast_to(np.eye(a.shape[1]), b.shape)
        group = term.copy()
        for i in range(1, 19):
            term = term @ b / i
            group = group + term
        for _ in range(s):
            group = group @ group
        out[idx] = group
    return out


@dataclass(frozen=True)
class StepInfo:
    """The figures of a step response of torque to a unit step of ``tau_d`` (python-control's ``step_info``).

    Attributes
    ----------
    overshoot_pct : float
        ``100 (peak - y_ss) / y_ss``, 0 if the response never exceeds ``y_ss``; %.
    undershoot_pct : float
        ``100 max(0, -min y) / y_ss``: how far it first goes the wrong way; %.
    rise_time_ms : float
        From the first time ``y >= 0.1 y_ss`` to the first time ``y >= 0.9 y_ss``, ms.
    settling_time_ms : float
        The last time ``|y - y_ss| > settling_band |y_ss|``, ms.
    peak_time_ms : float
        When the response is largest, ms.
    peak : float
        The largest torque, N m per N m of step.
    steady_state_value : float
        ``y_ss``, the loop's DC gain (exact; not 1 with leaky integrators).
    steady_state_error : float
        ``1 - y_ss``.
    settling_band : float
        The band of ``settling_time_ms``, a fraction of ``y_ss``.
    horizon_ms : float
        How far the response was followed; it had decayed to ``y_ss`` within rounding there.
    stable : bool
        False: the loop is unstable and every figure is NaN.
    """

    overshoot_pct: float
    undershoot_pct: float
    rise_time_ms: float
    settling_time_ms: float
    peak_time_ms: float
    peak: float
    steady_state_value: float
    steady_state_error: float
    settling_band: float
    horizon_ms: float
    stable: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite floats become ``None``)."""
        return json_safe(asdict(self))

    @classmethod
    def unstable(cls, settling_band: float, dc_gain: float) -> StepInfo:
        """The figures of an unstable loop: NaN, with the band and DC value as given."""
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, nan, dc_gain, 1.0 - dc_gain, settling_band, nan, False)


@dataclass(frozen=True, eq=False)
class StepResponse:
    """A step response at given times, as :meth:`Loop.step <sea_tune.analysis.loops.Loop.step>` returns it.

    Attributes
    ----------
    time_s : ndarray
        Times, s.
    torque : ndarray
        Spring torque per N m of ``tau_d`` step (dimensionless).
    name, model : str
        The controller, and ``"ideal"`` or ``"implementation"``.
    """

    time_s: np.ndarray
    torque: np.ndarray
    name: str = ""
    model: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"time_s": self.time_s.tolist(), "torque": self.torque.tolist()}

    def plot(self, *, ax: Any = None, **line_kw: Any) -> Any:
        """Torque against time in ms on ``ax`` (default: a new figure); returns the figure."""
        if ax is None:
            import matplotlib.pyplot as plt  # matplotlib loads here, on the first plot

            _, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(1e3 * self.time_s, self.torque, **line_kw)
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("torque / step")
        ax.set_title(f"{self.name} step".strip())
        ax.grid(True, alpha=0.3)
        return ax.figure


@dataclass(frozen=True, eq=False)
class StepSystem:
    """A step response as a knot recursion plus an exact continuous part between knots (module docstring).

    Attributes
    ----------
    M, v : ndarray
        ``X_{k+1} = M X_k + v`` (shapes ``(n, n)``, ``(n,)``).
    Ac, Bc, Cc : ndarray
        The continuous part between knots: ``(p, p)``, ``(p,)``, ``(p,)``.
    Dc : float
    P, F : ndarray
        ``xa = P X_k`` (``(p, n)``) and the held input ``u = F X_k + g`` (``(n,)``).
    g : float
    h : float
        Knot spacing, s.
    dc_gain : float
        The response's final value (exact, from the loop's DC gain).
    """

    M: np.ndarray
    v: np.ndarray
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: float
    P: np.ndarray
    F: np.ndarray
    g: float
    h: float
    dc_gain: float

    def coefficients(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(c(s), d(s))`` with ``y(t_k + s) = c(s) . X_k + d(s)``, for an array of ``s`` in ``[0, h]``."""
        s = np.asarray(s, float).ravel()
        p = self.Ac.shape[0]
        aug = np.zeros((p + 1, p + 1))
        aug[:p, :p], aug[:p, p] = self.Ac, self.Bc
        e = expm(aug[None] * s[:, None, None])  # one batched exponential: the report asks for 600 times a loop
        held = (self.Cc @ e[:, :p, p:])[:, 0] + self.Dc
        c = self.Cc @ e[:, :p, :p] @ self.P + held[:, None] * self.F
        return c, held * self.g

    def derivatives(self, s: float, x: np.ndarray, order: int = 2) -> list[float]:
        """``y, y', ..., y^(order)`` at ``t_k + s`` from the knot state ``x`` (s in ``[0, h]``)."""
        p = self.Ac.shape[0]
        aug = np.zeros((p + 1, p + 1))
        aug[:p, :p], aug[:p, p] = self.Ac, self.Bc
        e = expm(aug * s)
        u = float(self.F @ x + self.g)
        xa = e[:p, :p] @ (self.P @ x) + e[:p, p] * u
        out = [float(self.Cc @ xa) + self.Dc * u]
        rate = self.Ac @ xa + self.Bc * u  # xa' ; then each further derivative multiplies by Ac
        for _ in range(order):
            out.append(float(self.Cc @ rate))
            rate = self.Ac @ rate
        return out

    @cached_property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.M)))) if self.M.size else 0.0

    @cached_property
    def steady_state(self) -> np.ndarray:
        return np.linalg.solve(np.eye(self.M.shape[0]) - self.M, self.v)

    def horizon_knots(self) -> int:
        """Knots until the state has decayed by :data:`DECAY` (from the spectral radius), at most :data:`MAX_KNOTS`."""
        rho = self.spectral_radius
        if rho <= 0.0:
            return 64
        n = math.ceil(math.log(DECAY) / math.log(rho)) if rho < 1.0 else MAX_KNOTS
        return int(min(max(n + self.M.shape[0], 64), MAX_KNOTS))

    def knots(self, n: int) -> np.ndarray:
        """``X_0 .. X_{n-1}`` (rows), by blocks of :data:`BLOCK`: ``X_{k+j} - X_ss = M^j (X_k - X_ss)``."""
        dim = self.M.shape[0]
        xss = self.steady_state
        powers = np.empty((BLOCK, dim, dim))
        powers[0] = np.eye(dim)
        for j in range(1, BLOCK):
            powers[j] = self.M @ powers[j - 1]
        out = np.empty((n, dim))
        e = -xss
        for start in range(0, n, BLOCK):
            blk = powers @ e  # (BLOCK, dim)
            stop = min(start + BLOCK, n)
            out[start:stop] = blk[: stop - start] + xss
            e = self.M @ blk[-1]
        return out

    def response(self, t_s: np.ndarray) -> np.ndarray:
        """The torque at the times ``t_s`` (s, >= 0), exact between knots."""
        t = np.asarray(t_s, float)
        k = np.minimum(np.floor(t / self.h).astype(int), MAX_KNOTS * 4)
        s = t - k * self.h
        xs = self.knots(int(k.max()) + 1 if k.size else 1)
        c, d = self.coefficients(s)
        return np.einsum("ij,ij->i", c, xs[k.ravel()]) + d


class StepMethods:
    """``step(t)`` and ``step_info()`` of a loop, from its :class:`StepSystem` (``step_system``) and ``stable``.

    Both loops (:class:`~sea_tune.analysis.loops.ClosedLoop`,
    :class:`~sea_tune.analysis.sampled.SampledLoop`) take these two methods from here.
    """

    step_system: StepSystem
    stable: bool
    model: str

    def step(self, t_s: Any = None) -> StepResponse:
        """The torque's response to a unit step of ``tau_d`` at the times ``t_s`` (s; default 2001 up to past settling).

        Exact between samples too (the sampled loop's spring torque under the held, delayed command), as
        python-control's ``step_response`` is for a continuous system.
        """
        if t_s is None:
            info = self.step_info()
            end = info.horizon_ms if not math.isfinite(info.settling_time_ms) else 3.0 * info.settling_time_ms
            t = np.linspace(0.0, 1e-3 * min(max(end, 50.0), info.horizon_ms if info.stable else 50.0), 2001)
        else:
            t = np.asarray(t_s, float)
            if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(t < 0):
                raise ParameterError("t_s must be a non-empty 1-D array of finite times >= 0, s")
        name = getattr(getattr(self, "controller", None), "name", "")
        return StepResponse(t, self.step_system.response(t), name=name, model=self.model)

    def step_info(self, settling_band: float = 0.02) -> StepInfo:
        """Overshoot, rise, settling and peak times, steady-state error of the step response (:class:`StepInfo`).

        Kept per band: the summary and the figures ask the same loop.
        """
        band = check_settling_band(settling_band)
        memo = self.__dict__.setdefault("_step_info_memo", {})
        if band not in memo:
            sys = self.step_system
            memo[band] = step_info_of(sys, band) if self.stable else StepInfo.unstable(band, sys.dc_gain)
        return memo[band]


def step_info_of(sys: StepSystem, settling_band: float = 0.02) -> StepInfo:
    """The figures of ``sys``'s step response (see :class:`StepInfo`): sub-grid, then Newton steps."""
    band = check_settling_band(settling_band)
    yss = sys.dc_gain
    if not (math.isfinite(yss) and yss > 0):
        return StepInfo.unstable(band, yss)
    n = sys.horizon_knots()
    xs = sys.knots(n)
    s = np.arange(SUBGRID) * (sys.h / SUBGRID)
    c, d = sys.coefficients(s)
    y = (xs @ c.T + d).ravel()  # y[k * SUBGRID + j] at t_k + s_j
    dt = sys.h / SUBGRID
    ipk = int(np.argmax(y))
    peak, t_peak = _refine_max(sys, xs, ipk, y, dt)
    lo = float(min(np.min(y), 0.0))
    imin = int(np.argmin(y))
    if lo < 0.0:
        lo = min(lo, _refine_max(sys, xs, imin, -y, dt, sign=-1.0)[0])
    t10 = _first_cross(sys, xs, y, 0.1 * yss, dt)
    t90 = _first_cross(sys, xs, y, 0.9 * yss, dt)
    outside = np.flatnonzero(np.abs(y - yss) > band * abs(yss))
    if outside.size == 0:
        t_settle = 0.0
    else:
        i = int(outside[-1])
        level = yss + band * abs(yss) * (1.0 if y[i] > yss else -1.0)
        t_settle = _crossing(sys, xs, i, i + 1, level, dt) if i + 1 < y.size else math.nan
    ms = 1e3
    return StepInfo(
        overshoot_pct=max(0.0, 100.0 * (peak - yss) / yss),
        undershoot_pct=max(0.0, -100.0 * lo / yss),
        rise_time_ms=ms * (t90 - t10),
        settling_time_ms=ms * t_settle,
        peak_time_ms=ms * t_peak,
        peak=peak,
        steady_state_value=yss,
        steady_state_error=1.0 - yss,
        settling_band=band,
        horizon_ms=ms * n * sys.h,
    )


def _split(sys: StepSystem, t: float, nknots: int) -> tuple[int, float]:
    k = min(int(t // sys.h), nknots - 1)
    return k, t - k * sys.h


def _refine_max(sys: StepSystem, xs: np.ndarray, i: int, y: np.ndarray, dt: float,
                sign: float = 1.0) -> tuple[float, float]:
    """The largest ``sign * y`` near sub-grid point ``i``: Newton steps on ``y' = 0``, kept in the bracket."""
    best_t, best = i * dt, sign * float(y[i])
    a, b = max(i - 1, 0) * dt, min(i + 1, y.size - 1) * dt
    t = best_t
    for _ in range(8):
        k, s = _split(sys, t, xs.shape[0])
        d = sys.derivatives(s, xs[k], 2)
        val = sign * d[0]
        if val > best:
            best, best_t = val, t
        if d[2] * sign >= 0:  # not concave here: no Newton step to a maximum
            break
        step = -d[1] / d[2]
        t_new = min(max(t + step, a), b)
        if abs(t_new - t) <= 1e-15 * max(abs(t), sys.h):
            break
        t = t_new
    return sign * best, best_t


def _first_cross(sys: StepSystem, xs: np.ndarray, y: np.ndarray, level: float, dt: float) -> float:
    hit = np.flatnonzero(y >= level)
    if hit.size == 0:
        return math.nan
    i = int(hit[0])
    return 0.0 if i == 0 else _crossing(sys, xs, i - 1, i, level, dt)


def _crossing(sys: StepSystem, xs: np.ndarray, i0: int, i1: int, level: float, dt: float) -> float:
    """Where ``y = level`` between sub-grid points ``i0`` and ``i1``: safeguarded Newton (bisection fallback)."""
    a, b = i0 * dt, i1 * dt

    def f(t: float) -> tuple[float, float]:
        k, s = _split(sys, t, xs.shape[0])
        d = sys.derivatives(s, xs[k], 1)
        return d[0] - level, d[1]

    fa = f(a)[0]
    t = 0.5 * (a + b)
    for _ in range(60):
        ft, dft = f(t)
        if ft == 0.0:
            return t
        if (ft > 0) == (fa > 0):
            a, fa = t, ft
        else:
            b = t
        t_new = t - ft / dft if dft != 0 else 0.5 * (a + b)
        if not a < t_new < b:
            t_new = 0.5 * (a + b)
        if abs(t_new - t) <= 1e-14 * max(t, sys.h) or b - a <= 1e-15 * max(b, sys.h):
            return t_new
        t = t_new
    return t


def sampled_step_info(time_s: np.ndarray, torque: np.ndarray, final_value: float, settling_band: float = 0.02) -> StepInfo:
    """The figures of a step response known only at samples (a bench log), crossings interpolated linearly.

    ``time_s`` from the step (s), ``torque`` per unit step, ``final_value`` the response's final value
    (as an engineer reads it off a log). The same definitions as :class:`StepInfo`; between samples
    nothing is known, so the peak is the largest sample.
    """
    band = check_settling_band(settling_band)
    t, y = np.asarray(time_s, float), np.asarray(torque, float)
    yss = float(final_value)
    if not (math.isfinite(yss) and yss > 0 and np.all(np.isfinite(y))):
        return StepInfo.unstable(band, yss)

    def cross(i0: int, i1: int, level: float) -> float:
        if y[i1] == y[i0]:
            return float(t[i1])
        return float(t[i0] + (level - y[i0]) * (t[i1] - t[i0]) / (y[i1] - y[i0]))

    def first(level: float) -> float:
        hit = np.flatnonzero(y >= level)
        return math.nan if hit.size == 0 else (float(t[0]) if hit[0] == 0 else cross(int(hit[0]) - 1, int(hit[0]), level))

    ipk = int(np.argmax(y))
    outside = np.flatnonzero(np.abs(y - yss) > band * abs(yss))
    if outside.size == 0:
        t_settle = float(t[0])
    elif outside[-1] + 1 < y.size:
        i = int(outside[-1])
        t_settle = cross(i, i + 1, yss + band * abs(yss) * (1.0 if y[i] > yss else -1.0))
    else:
        t_settle = math.nan
    ms = 1e3
    return StepInfo(
        overshoot_pct=max(0.0, 100.0 * (float(y[ipk]) - yss) / yss),
        undershoot_pct=max(0.0, -100.0 * float(min(y.min(), 0.0)) / yss),
        rise_time_ms=ms * (first(0.9 * yss) - first(0.1 * yss)),
        settling_time_ms=ms * t_settle,
        peak_time_ms=ms * float(t[ipk]),
        peak=float(y[ipk]),
        steady_state_value=yss,
        steady_state_error=1.0 - yss,
        settling_band=band,
        horizon_ms=ms * float(t[-1]),
    )
