"""A quick screen of MRAC's adaptation before it is flashed: does ``c_hat`` diverge on the locked-output plant?

The bench (:mod:`sea_tune.bench`) answers this over a whole protocol, which
takes seconds. Export needs only a yes or no: the program's own arithmetic
(the header's, in double) runs here in plain Python on the linear plant with
the output locked, discretised exactly with the zero-order hold and the
program's delay, for :data:`SCREEN_S` seconds of a :data:`SCREEN_AMPLITUDE_NM`
N m sine at :data:`SCREEN_HZ` Hz. Divergence is the bench's criterion: the
loop frozen at some ``c_hat`` the run reached is unstable (or ``c_hat`` is
not finite). A pass is no proof that the time-varying loop is stable.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..bench.program import ControllerProgram
from ..model.problem import Problem

__all__ = ["SCREEN_AMPLITUDE_NM", "SCREEN_HZ", "SCREEN_S", "adaptation_screen"]

SCREEN_S = 2.0
SCREEN_HZ = 1.0
SCREEN_AMPLITUDE_NM = 10.0


def _zoh(problem: Problem, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``x+ = phi x + gamma u`` for the locked plant, state (deflection, motor velocity), by Van Loan (mpmath)."""
    import mpmath

    p = problem.plant
    j, b, k = p.inertia, p.damping, p.stiffness
    a = mpmath.matrix([[0, 1, 0], [-k / j, -b / j, 1 / j], [0, 0, 0]]) * T
    e = mpmath.expm(a)
    phi = np.array([[float(e[r, c]) for c in range(2)] for r in range(2)])
    return phi, np.array([float(e[0, 2]), float(e[1, 2])])


def _run(prog: ControllerProgram, problem: Problem) -> np.ndarray:
    """``c_hat`` at each sample of the screen run (the step function's arithmetic, double DF2T)."""
    fs, ad = prog.sample_hz, prog.adaptation
    assert ad is not None
    (p00, p01), (p10, p11) = _zoh(problem, 1.0 / fs)[0].tolist()
    g0, g1 = _zoh(problem, 1.0 / fs)[1].tolist()
    k = problem.plant.stiffness
    states = [[0.0] * (2 * len(p.sections)) for p in prog.paths]
    n = int(round(SCREEN_S * fs))
    d, q = 0.0, 0.0  # deflection (rad) and motor velocity (rad/s): Python floats, which overflow to inf quietly
    queue = [0.0] * prog.delay_samples
    c_hat, b_hat, g = ad.c0, ad.b0, ad.rho / fs
    out = np.empty(n)
    for i in range(n):
        tau_k = k * d
        inp = (SCREEN_AMPLITUDE_NM * math.sin(2 * math.pi * SCREEN_HZ * i / fs), tau_k, q, 0.0)
        s: dict[str, float] = {}
        for p, z in zip(prog.paths, states):
            v = inp[p.input]
            for m, (b0, b1, b2, a1, a2) in enumerate(p.sections):
                y = b0 * v + z[2 * m]
                z[2 * m] = b1 * v - a1 * y + z[2 * m + 1]
                z[2 * m + 1] = b2 * v - a2 * y
                v = y
            s[p.name] = p.gain * v
        u = sum(s[p.name] for p in prog.law_paths) + c_hat * tau_k + b_hat * s["deriv"]
        if ad.adapt_c:
            e = (s["deriv"] - s["ref_rate"]) + ad.lam * (tau_k - s["ref"])
            c_new = c_hat - g * (e * tau_k + ad.sigma * c_hat)
            if ad.adapt_b:
                b_hat = b_hat - g * (e * s["deriv"] + ad.sigma * b_hat)
            c_hat = c_new
        out[i] = c_hat
        if not (math.isfinite(c_hat) and math.isfinite(d)):
            return out[: i + 1]
        queue.append(u)
        u_applied = queue.pop(0)
        d, q = p00 * d + p01 * q + g0 * u_applied, p10 * d + p11 * q + g1 * u_applied
    return out


def adaptation_screen(prog: ControllerProgram, controller: Any, problem: Problem, gains: Any) -> dict[str, Any] | None:
    """The screen's verdict for an MRAC program with adaptation on; None otherwise.

    Returns
    -------
    dict or None
        ``c_hat`` range (``min``, ``max``), ``diverged`` (bool) and ``reason``.
    """
    from ..analysis.sampled import SampledLoop

    ad = prog.adaptation
    if ad is None or not (ad.adapt_c or ad.adapt_b):
        return None
    c = _run(prog, problem)
    lo, hi = float(np.min(c)), float(np.max(c))
    finite = math.isfinite(lo) and math.isfinite(hi)
    stable = finite and all(SampledLoop(controller, problem, replace(gains, c_hat=ci)).stable for ci in {lo, hi})
    reason = (f"MRAC's adaptation diverges: in a {SCREEN_S:g} s, {SCREEN_AMPLITUDE_NM:g} N m, {SCREEN_HZ:g} Hz sine "
              f"on the locked plant c_hat reached [{lo:.4g}, {hi:.4g}], where the frozen loop is unstable "
              f"(rho = {ad.rho:g} at {prog.sample_hz:g} Hz: lower rho with --gains, e.g. 1e-4, or set "
              "[bench] adapt = false)") if not stable else (
              f"MRAC's adaptation stayed in c_hat [{lo:.4g}, {hi:.4g}] in a {SCREEN_S:g} s screen (no proof)")
    return {"c_hat_min": lo, "c_hat_max": hi, "diverged": not stable, "reason": reason}
