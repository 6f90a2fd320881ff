"""sea_tune's Brent root finder is scipy.optimize.brentq's algorithm: the same root to the last bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from sea_tune.analysis.search import brentq


def _cases():
    rng = np.random.default_rng(0)
    for _ in range(300):
        c = rng.normal(size=4)
        r = rng.uniform(-2, 2)
        yield (lambda x, c=c, r=r: (x - r) * (1 + c[0] ** 2 + abs(c[1]) * math.sin(3 * x) ** 2) + c[2] ** 2 * (x - r) ** 3), r - 3.1, r + 2.7
    yield (lambda x: math.exp(x) - 5.0), 0.0, 10.0
    yield (lambda x: x ** 3 - 2.0 * x - 5.0), 2.0, 3.0  # Newton's example
    yield (lambda x: math.tanh(50 * (x - 0.3))), -1.0, 1.0
    yield (lambda x: x - math.cos(x)), 0.0, 1.0


@pytest.mark.parametrize("tols", [{}, {"xtol": 1e-14, "rtol": 1e-15}, {"xtol": 1e-6, "rtol": 1e-10}])
def test_same_root_as_scipy_to_the_bit(tols):
    for f, a, b in _cases():
        assert brentq(f, a, b, **tols) == scipy_brentq(f, a, b, **tols)


def test_endpoint_roots_signs_and_iteration_limit():
    assert brentq(lambda x: x, 0.0, 1.0) == 0.0 and brentq(lambda x: x - 1.0, 0.0, 1.0) == 1.0
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(RuntimeError, match="did not converge"):
        brentq(lambda x: math.tanh(50 * (x - 0.3)), -1.0, 1.0, maxiter=3)
