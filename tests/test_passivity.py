"""The exact passivity certificate on hand-built impedances with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from sea_tune import certify
from sea_tune.exact.poly import re_product_conj
from sea_tune.exact.sign import is_hurwitz, nonnegative_on_halfline


def asc(*desc: float) -> list[float]:
    """Ascending coefficients from descending ones (as written on paper)."""
    return list(desc[::-1])


@pytest.mark.parametrize(
    ("den", "expected"),
    [
        (asc(1, 2, 1), True),
        (asc(1, 0, 1), False),  # roots on the imaginary axis
        (asc(1, -1, 1), False),
        (asc(1, 3, 3, 1), True),
        (asc(1, 1, 1, 5), False),  # positive coefficients, yet unstable
        (asc(1, 2, 3, 4, 5), False),
        (asc(1, 4, 6, 4, 1), True),
        (asc(2.0), True),
        (asc(1, 0), False),  # pole at the origin
    ],
)
def test_hurwitz(den, expected):
    assert is_hurwitz(den) is expected
    roots = np.roots(den[::-1]) if len(den) > 1 else np.empty(0)
    assert expected == bool(np.all(roots.real < 0))


def test_resistor_capacitor_inductor():
    assert certify([2.0], [1.0]).passive  # a resistor
    rl = certify(asc(1, 2), asc(1))  # R + L s is improper but positive real; D = 1 is Hurwitz
    assert rl.passive and rl.min_re_z == pytest.approx(2.0)


def test_strictly_proper_first_order():
    # Z = 1/(s+1): Re Z = 1/(1+w^2) -> 0+ as w -> inf
    c = certify([1.0], asc(1, 1))
    assert c.passive and not c.touches_zero
    assert c.min_re_z == 0.0 and c.min_re_z_hz == math.inf


def test_relative_degree_two_is_not_passive():
    c = certify([1.0], asc(1, 1, 1))
    assert c.stable and not c.passive
    # Re Z = (1 - w^2)/|D|^2: negative beyond 1 rad/s
    assert c.min_re_z < 0 and c.min_re_z_hz > 1 / (2 * math.pi)


def test_zero_at_dc():
    # Z = s/(s^2 + s + 1): Re Z = w^2/|D|^2 >= 0, zero at w = 0
    c = certify(asc(1, 0), asc(1, 1, 1))
    assert c.passive
    assert c.min_re_z == 0.0 and c.min_re_z_hz == 0.0


def test_lossless_inductor_is_marginally_passive():
    # Z = s: Re Z = 0 for every w, so r is the zero polynomial
    c = certify([0.0, 1.0], [1.0])
    assert c.passive and c.touches_zero and c.min_re_z == 0.0


def test_zero_and_derivative_at_dc():
    # Z = 2s/(s+1): Re Z = 2 w^2/(1+w^2) >= 0, zero at w = 0
    c = certify(asc(2, 0), asc(1, 1))
    assert c.passive and c.min_re_z_hz == 0.0


def test_double_root_touches_zero_and_is_passive():
    # r(x) = (x - 1)^2 exactly: build N/D with Re[N D*] = (w^2 - 1)^2 and D Hurwitz.
    # D = (s+1)^2 = s^2 + 2s + 1 -> A_D = 1 - x, B_D = 2; N = (1 - x)... choose N(s) = s^2 + 1 + 0 s:
    # A_N = 1 - x, B_N = 0  => r = (1 - x)^2.
    num, den = asc(1, 0, 1), asc(1, 2, 1)
    assert re_product_conj(num, den) == [1, -2, 1]
    c = certify(num, den)
    assert c.passive and c.touches_zero
    assert c.min_re_z == pytest.approx(0.0, abs=1e-15)
    assert c.min_re_z_hz == pytest.approx(1 / (2 * math.pi), rel=1e-6)
    # any lowering by a dyadic epsilon breaks it
    eps = 2.0**-30
    assert not certify(asc(1, 0, 1 - eps), den).passive or not certify(asc(1 + eps, 0, 1), den).passive


@pytest.mark.parametrize(
    ("r", "expected"),
    [
        ([1, -2, 1], (True, True)),  # (x-1)^2
        ([-1, 0, 1], (False, False)),  # simple root at 1
        ([0, 0, 1], (True, False)),  # x^2: root only at 0
        ([0, -1, 1], (False, False)),  # x(x-1)
        ([1, 2, 1], (True, False)),  # (x+1)^2: roots at -1 only
        ([0], (True, True)),
        ([-1], (False, False)),
        ([4, -12, 13, -6, 1], (True, True)),  # (x-1)^2 (x-2)^2
        ([-2, 5, -4, 1], (False, False)),  # (x-1)^2 (x-2): sign change at 2
        ([1, -3, 3, -1], (False, False)),  # -(1-x)^3: triple root flips sign
    ],
)
def test_nonnegative_on_halfline(r, expected):
    assert nonnegative_on_halfline(r) == expected


def test_unstable_denominator_is_not_passive_even_with_positive_real_part():
    c = certify([1.0], asc(1, -1))  # 1/(s - 1): Re = -1/(1+w^2) < 0 and unstable
    assert not c.stable and not c.passive
    c2 = certify(asc(1, 0, 2), asc(1, 0, 1, 1))  # positive-coefficient unstable cubic
    assert not c2.stable and not c2.passive


def _dense_min_re(num, den):
    w = np.concatenate([[0.0], np.logspace(-4, 5, 40001)])
    s = 1j * w
    z = np.polyval(num[::-1], s) / np.polyval(den[::-1], s)
    return z.real.min()


@settings(derandomize=True, max_examples=150, deadline=None)
@given(
    zeros=hs.lists(hs.floats(0.05, 50.0), min_size=0, max_size=3),
    poles=hs.lists(hs.floats(0.05, 50.0), min_size=1, max_size=4),
    gain=hs.floats(0.1, 10.0),
)
def test_random_real_pole_zero_impedances_agree_with_dense_grid(zeros, poles, gain):
    """Verdict and margin on random stable Z with real poles and zeros (left or right half plane)."""
    num = np.array([gain])
    for i, z in enumerate(zeros):
        num = np.convolve(num, [z if i % 2 == 0 else -z, 1.0])  # alternate LHP / RHP zeros
    den = np.array([1.0])
    for p in poles:
        den = np.convolve(den, [p, 1.0])
    c = certify(list(num), list(den))
    grid_min = _dense_min_re(list(num), list(den))
    assert c.stable
    assert c.min_re_z <= grid_min + 1e-9 * max(1.0, abs(grid_min))
    if grid_min < -1e-9:
        assert not c.passive
    if c.passive:
        assert grid_min >= -1e-12
    # the margin is reached where the certificate says
    if math.isfinite(c.min_re_z_hz):
        w = 2 * math.pi * c.min_re_z_hz
        val = (np.polyval(num[::-1], 1j * w) / np.polyval(den[::-1], 1j * w)).real
        assert val == pytest.approx(c.min_re_z, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize(
    ("r", "lo", "hi", "expected"),
    [
        ([-1, 0, 1], 1, 4, (True, False)),  # x^2 - 1 >= 0 on [1, 4], zero at the end point only
        ([-1, 0, 1], 0.5, 4, (False, False)),
        ([4, -4, 1], 0, 3, (True, True)),  # (x - 2)^2 touches inside
        ([2, -3, 1], 1, 2, (False, False)),  # (x-1)(x-2) < 0 between its roots
        ([2, -3, 1], 2, None, (True, False)),
        ([-2, 3, -1], 1, 2, (True, False)),  # -(x-1)(x-2) >= 0 on [1, 2]: both end points are roots
        ([0, 0, -1, 1], 0, 1, (False, False)),  # x^2 (x - 1) <= 0 on [0, 1]
        ([0, 0, -1, 1], 1, 10, (True, False)),
    ],
)
def test_nonnegative_on_interval(r, lo, hi, expected):
    from sea_tune.exact.sign import nonnegative_on_interval

    assert nonnegative_on_interval(r, lo, hi) == expected


def test_alpha_search_terminates_when_the_supremum_is_zero():
    from sea_tune.exact.passivity import largest_nonnegative_shift
    from sea_tune.exact.rational import Q

    # r(alpha) = x - alpha: any alpha > 0 makes it negative near x = 0
    assert largest_nonnegative_shift([Q(0), Q(1)], [Q(1)]) == 0.0


@pytest.mark.parametrize(
    ("num", "den", "match"),
    [([1.0], [0.0], "zero polynomial"), ([float("nan")], [1.0, 1.0], "non-finite"), ([1.0], [1.0, float("inf")], "non-finite")],
)
def test_certify_rejects_degenerate_input(num, den, match):
    from sea_tune import SeaTuneError

    with pytest.raises(SeaTuneError, match=match):
        certify(num, den)


def test_certify_handles_extreme_coefficients_and_minimum_at_infinity():
    assert certify([1e200, 1e200], [1e-200, 1e200, 1e200]).passive
    c = certify([2, 0, 5, 0, 4, 0, 1], [1])  # Re Z = 2 - 5 w^2 + 4 w^4 - w^6 -> -inf
    assert not c.passive and c.min_re_z == -math.inf


def test_interval_order_checked():
    from sea_tune.exact.sign import nonnegative_on_interval

    with pytest.raises(ValueError, match="lo > hi"):
        nonnegative_on_interval([-1, 1], 3, 2)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(roots=hs.lists(hs.tuples(hs.floats(-5.0, 5.0), hs.floats(0.0, 5.0)), min_size=1, max_size=4))
def test_hurwitz_agrees_with_the_roots(roots):
    """Polynomials built from known roots; skip those with a root within 1e-6 of the axis."""
    if any(abs(re) < 1e-6 for re, _ in roots):
        return
    poly = np.array([1.0])
    for re, im in roots:
        factor = [re * re + im * im, -2 * re, 1.0] if im > 0 else [-re, 1.0]
        poly = np.convolve(poly, factor)
    assert is_hurwitz(list(poly)) == all(re < 0 for re, _ in roots)
