"""Issue 15's speed levers keep their answers: the lazy remainder of an expansion, the alpha search's float crossing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sea_tune.analysis.alpha import CROSSING_XTOL, _float_crossing
from sea_tune.analysis.series import series_expansion
from sea_tune.exact.interval import Expansion, certify_nonnegative


def _cos_value(shift: float):
    """``cos(theta) + shift`` as an arb series in t at ``theta = c + t0 + t``, counting the ball evaluations."""
    import flint

    balls = [0]

    def value(c: float, t0, n: int):
        if not (flint.arb(t0) == 0):
            balls[0] += 1
        th = flint.acb_series([flint.acb(c) + flint.acb(t0), 1], prec=n)
        return th.cos() + shift

    def values(th: np.ndarray) -> np.ndarray:
        return np.cos(th) + shift

    return value, values, balls


def _eager(expand):
    """The same expansions with their remainder computed at once (the behaviour before the lazy tail)."""

    def go(c: float, a: float, b: float) -> Expansion:
        e = expand(c, a, b)
        return Expansion(e.coeffs, e.bound)

    return go


@pytest.mark.parametrize("shift, hi, fewer", [(1.0 + 1e-6, 3.0, False), (0.2, 1.3, False), (1.0 + 1e-9, math.pi, True),
                                             (0.9, 2.9, False), (1.0 + 1e-7, 3.14159, True)])
def test_a_lazy_remainder_gives_the_same_verdict_with_fewer_ball_evaluations(shift, hi, fewer):
    """The remainder's ball evaluation is skipped where the Taylor polynomial alone already fails: the
    verdict, the smallest value seen and the expansion count are those of the eager expansions."""
    value, values, balls = _cos_value(shift)
    lazy = certify_nonnegative(series_expansion(value), values, 0.0, hi)
    lazy_balls = balls[0]
    balls[0] = 0
    eager = certify_nonnegative(_eager(series_expansion(value)), values, 0.0, hi)
    assert (lazy.ok, lazy.min_value, lazy.argmin, lazy.witness, lazy.evaluations) == \
        (eager.ok, eager.min_value, eager.argmin, eager.witness, eager.evaluations)
    assert lazy.ok is (shift + math.cos(hi) > 0)
    # a proof that bisects has failed intervals, whose remainders the lazy one mostly never computes
    assert lazy_balls < balls[0] if fewer else lazy_balls <= balls[0]


def test_an_expansion_whose_remainder_cannot_be_bounded_proves_nothing():
    def boom():
        raise ZeroDivisionError

    import flint

    e = Expansion([flint.acb(1)], None, boom)
    assert e.bound is None


@pytest.mark.parametrize("root", [0.6315044650133796, 0.3069, 1e-3, 0.999])
def test_the_float_crossing_is_brackets_root_to_its_tolerance(root):
    calls = []

    def margin(x: float) -> float:
        calls.append(x)
        return -1.0 if x > root + 0.05 else math.tanh(3 * (root - x))  # unstable beyond a point: -1

    x = _float_crossing(margin)
    assert abs(x - root) <= 2 * CROSSING_XTOL
    assert len(calls) == len(set(calls)) <= 30  # the bisection to the same tolerance took 36 after its 2 ends


def test_the_float_crossing_of_a_margin_of_one_sign_is_an_end():
    assert _float_crossing(lambda x: -1.0) == 0.0
    assert _float_crossing(lambda x: 0.0) == 0.0
    assert _float_crossing(lambda x: 1.0 + x) == 1.0
