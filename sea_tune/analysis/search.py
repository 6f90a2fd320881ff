"""Vectorised one-dimensional searches on a bracket: each round evaluates a whole grid at once.

The frequency responses of the sampled loop cost about the same for one
frequency as for a few dozen (their polynomials are evaluated as arrays), so
a search that evaluates 33 points per round and keeps the bracket around the
best one needs about 12 calls where a golden-section or bisection search
needs 60 to 80.
"""

from __future__ import annotations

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
