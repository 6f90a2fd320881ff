"""Vectorised one-dimensional searches on a bracket: each round evaluates a whole grid at once.

The frequency responses of the sampled loop cost about the same for one
frequency as for a few dozen (their polynomials are evaluated as arrays), so
a search that evaluates 33 points per round and keeps the bracket around the
best one needs about 12 calls where a golden-section or bisection search
needs 60 to 80.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

#: points per round: each round shrinks the bracket to 2/(ZOOM_POINTS - 1) of its width
ZOOM_POINTS = 33
#: rounds at most (the bracket reaches the floating-point resolution well before)
ZOOM_ROUNDS = 40


def zoom_argmax(fun: Callable[[np.ndarray], np.ndarray], a: float, b: float, rtol: float = 1e-15) -> tuple[float, float]:
    """``(x, fun(x))`` at the largest value of a unimodal ``fun`` on ``[a, b]``, to ``rtol`` times ``b`` in x.

    ``fun`` maps an array of abscissae to an array of values.
    """
    best_x, best_v = a, -np.inf
    for _ in range(ZOOM_ROUNDS):
        x = np.linspace(a, b, ZOOM_POINTS)
        v = np.asarray(fun(x), float)
        i = int(np.argmax(v))
        if v[i] > best_v:
            best_x, best_v = float(x[i]), float(v[i])
        a, b = x[max(i - 1, 0)], x[min(i + 1, ZOOM_POINTS - 1)]
        if b - a <= rtol * abs(b) or b <= a:
            break
    return best_x, best_v


def zoom_first(pred: Callable[[np.ndarray], np.ndarray], a: float, b: float, rtol: float = 1e-12) -> tuple[float, float]:
    """A bracket ``(lo, hi)``, ``hi - lo <= rtol * hi``, of the first point of ``(a, b]`` where ``pred`` holds.

    ``pred`` (an array of abscissae to an array of booleans) must be false at
    ``a`` and true at ``b``; the bracket holds the first change from false to
    true that each round's grid sees.
    """
    for _ in range(ZOOM_ROUNDS):
        if not b - a > rtol * abs(b):
            break
        x = np.linspace(a, b, ZOOM_POINTS)
        hit = np.asarray(pred(x[1:-1]), bool)
        j = int(np.argmax(hit)) if hit.any() else ZOOM_POINTS - 2  # index into x[1:-1]; none: the last cell
        a, b = (x[j], x[j + 1]) if hit.any() else (x[-2], x[-1])
    return float(a), float(b)


def brentq(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12, rtol: float = 8.881784197001252e-16,
           maxiter: int = 100) -> float:
    """A root of ``f`` on the bracket ``[a, b]`` by scipy.optimize.brentq's algorithm, step for step.

    The same floating-point operations in the same order as scipy's C ``brentq`` give the same root to
    the last bit (tested), without importing scipy.optimize (0.4 s of any command that needs one root).
    ``xtol``, ``rtol`` and ``maxiter`` are scipy's. Raises ValueError if ``f(a)`` and ``f(b)`` have the
    same sign, RuntimeError if no root is found within ``maxiter`` iterations.
    """
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = float(f(xpre)), float(f(xcur))
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = float(f(xcur))
    raise RuntimeError(f"brentq did not converge in {maxiter} iterations")
