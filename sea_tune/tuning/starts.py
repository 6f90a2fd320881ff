"""Start points of the multi-start search, in log-gains, and the map back to gains."""

from __future__ import annotations

import math

import numpy as np

from .formulation import RUN_DEFAULTS, Resolved, RunOptions

#: fixed starts of every solve besides the reference: a Halton design in the log-gain box within this
#: factor of the reference (seed-independent, so that every seed and every multistart count sees them)
CORE_STARTS = 4
CORE_SPAN = 10.0


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, d: int) -> np.ndarray:
    """Points 1..n of the unscrambled Halton sequence in ``[0, 1)^d`` (point 0 is the origin).

    The radical inverse of the index in the first ``d`` primes; the same
    points as ``scipy.stats.qmc.Halton(d, scramble=False).random(n + 1)[1:]``,
    without importing scipy.stats (0.75 s of every ``solve``).
    """
    if d > len(_PRIMES):
        raise ValueError(f"halton: at most {len(_PRIMES)} dimensions, got {d}")
    out = np.zeros((n, d))
    for j, b in enumerate(_PRIMES[:d]):
        for i in range(1, n + 1):
            f, x, k = 1.0, 0.0, i
            while k:
                f /= b
                x += f * (k % b)
                k //= b
            out[i - 1, j] = x
    return out


def start_points(r: Resolved, n: int, opts: RunOptions = RUN_DEFAULTS) -> list[np.ndarray]:
    """Starting points in log-gains: the start, a fixed design, then ``n - 1`` seeded random points.

    The start (the reference, or ``opts.start``: a warm start) comes first; then
    :data:`CORE_STARTS` points of an unscrambled Halton sequence within
    :data:`CORE_SPAN` times the start either side (the same for every seed:
    on the default problem under ``--ideal`` the best cascaded PID lies about
    10x from the Table 2 gains in the integral gains, out of reach of most
    random starts); then ``n - 1`` seeded uniform points up to 3x either side.
    Every point is clipped into the bounds. A warm start with ``n = 1`` is
    the one start: a continuation from a neighbouring solution (the fronts'
    chains), not a fresh search.
    """
    rng = np.random.default_rng(r.spec.seed)
    first = opts.start if opts.start is not None else r.start
    x_start = np.array([math.log(first[k]) for k in r.free])
    lb = np.array([math.log(r.bounds[k][0]) for k in r.free])
    ub = np.array([math.log(r.bounds[k][1]) for k in r.free])
    if opts.warm_started and n == 1:
        return [x_start]
    core = halton(CORE_STARTS, x_start.size)
    fixed = [np.clip(x_start + (2 * h - 1) * math.log(CORE_SPAN), lb, ub) for h in core]
    rand = [np.clip(x_start + rng.uniform(-1.0, 1.0, size=x_start.size) * math.log(3.0), lb, ub) for _ in range(n - 1)]
    return [x_start, *fixed, *rand]


def values_from_log(r: Resolved, x: np.ndarray) -> dict[str, float]:
    """Free gains from log values, clipped into their bounds."""
    return {n: min(max(math.exp(xi), r.bounds[n][0]), r.bounds[n][1]) for n, xi in zip(r.free, x)}
