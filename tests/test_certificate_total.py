"""The certificate is total: every rational Z, proper or not, any coefficient type and scale.

Reference verdicts come from positive-real theory (Anderson & Vongpanitlerd,
Network Analysis and Synthesis, Sec. 5.1: at most a simple pole at infinity,
with a positive residue) and, for 500 random impedances, from an independent
50-digit mpmath computation (``mp_reference.py``).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from fractions import Fraction

import numpy as np
import pytest
from certificate_cases import cases, even_part, mul, odd_part
from hypothesis import given, settings
from hypothesis import strategies as hs
from mp_reference import reference

from sea_tune import CPIDGains, ParameterError, Plant, certify, certify_controller, get_controller
from sea_tune.exact.rational import Q
from sea_tune.exact.sign import is_hurwitz, nonnegative_on_interval


def asc(*desc):
    """Ascending coefficients from descending ones (as written on paper)."""
    return list(desc[::-1])


def assert_margin_agrees(c):
    """The float margin never contradicts the exact verdict (the module's documented convention)."""
    assert not math.isnan(c.min_re_z) and not math.isnan(c.min_re_z_hz)
    assert (c.min_re_z >= 0) == c.nonnegative_real_part, c
    if c.touches_zero:
        assert c.min_re_z == 0.0
    assert c.min_re_z_hz >= 0


# ------------------------------------------------------------ behaviour at infinity

INFINITY = [
    # (Z, num, den, passive, reason pattern)
    ("-s", [0, -1], [1], False, r"Z ~ -1 s at infinity, a pole with a negative residue"),
    ("1 - s", [1, -1], [1], False, r"Z ~ -1 s at infinity, a pole with a negative residue"),
    ("-s + 1/(s+1)", asc(-1, -1, 1), asc(1, 1), False, r"Z ~ -1 s at infinity"),
    ("-2 s + (s+2)/(s+1)", asc(-2, -1, 2), asc(1, 1), False, r"Z ~ -2 s at infinity"),
    ("s^3", [0, 0, 0, 1], [1], False, r"Z grows like s\^3 at infinity; a positive-real Z has at most a simple pole"),
    ("s^2", [0, 0, 1], [1], False, r"grows like s\^2"),
    ("s^4 + 1", asc(1, 0, 0, 0, 1), [1], False, r"grows like s\^4"),
    ("(s^3 + 1)/(s + 1)", asc(1, 0, 0, 1), asc(1, 1), False, r"grows like s\^2"),
    ("s", [0, 1], [1], True, r"marginally passive: lossless, Re Z\(jw\) = 0 for all w"),
    ("s + 1", [1, 1], [1], True, r"passive: stable, Re Z\(jw\) >= 0 for all w, and Z ~ 1 s at infinity"),
    ("2 s + 3", [3, 2], [1], True, r"Z ~ 2 s at infinity"),
    ("(s^2+s+1)/(s+1) = s + 1/(s+1)", asc(1, 1, 1), asc(1, 1), True, r"Z ~ 1 s at infinity"),
    ("(s^2+2s+2)/(s+1)", asc(1, 2, 2), asc(1, 1), True, r"Z ~ 1 s at infinity"),
    ("s + 1/(s^2+s+1): Re Z < 0", asc(1, 1, 1, 1), asc(1, 1, 1), False, r"not passive: Re Z < 0, min -"),
    ("(s+2)/(s+1): biproper", asc(1, 2), asc(1, 1), True, r"^passive: stable and Re Z\(jw\) >= 0 for all w$"),
    ("1/(s+1): relative degree 1", [1], asc(1, 1), True, r"^passive: stable and Re Z"),
    ("1/(s+1)^2: relative degree 2", [1], asc(1, 2, 1), False, r"not passive: Re Z < 0"),
    ("-1/(s+1)", [-1], asc(1, 1), False, r"not passive: Re Z < 0"),
    ("0", [0], asc(1, 1), True, r"lossless"),
]


@pytest.mark.parametrize(("name", "num", "den", "passive", "reason"), INFINITY, ids=[c[0] for c in INFINITY])
@pytest.mark.parametrize("margin", [True, False])
def test_improper_and_proper_impedances(name, num, den, passive, reason, margin):
    c = certify(num, den, margin=margin)
    assert c.passive is passive
    assert c.stable  # every denominator above is Hurwitz: the verdict is about infinity and Re Z
    if margin:
        assert re_match(reason, c.reason), c.reason
        assert_margin_agrees(c)
    else:
        assert math.isnan(c.min_re_z) and math.isnan(c.min_re_z_hz)
    assert c.passive == (reference(num, den).passive)


def re_match(pattern, text):
    return re.search(pattern, text) is not None


def test_improper_real_part_growing_is_reported_consistently():
    # Z = s^4 + 1: Re Z = 1 + w^4 >= 1 grows without bound; the margin is its finite minimum at 0 Hz,
    # and the verdict fails on the quadruple pole at infinity alone
    c = certify(asc(1, 0, 0, 0, 1), [1])
    assert c.stable and c.nonnegative_real_part and not c.passive
    assert c.min_re_z == 1.0 and c.min_re_z_hz == 0.0
    # Z = s^2: Re Z = -w^2 -> -inf, and the infimum is approached at infinity
    c = certify([0, 0, 1], [1])
    assert not c.nonnegative_real_part and c.min_re_z == -math.inf and c.min_re_z_hz == math.inf


# -------------------------------------------------------- poles on the imaginary axis


@pytest.mark.parametrize(
    ("num", "den", "reason", "nonneg", "touches", "min_re"),
    [
        ([1], [0, 1], r"a pole at s = 0 on the imaginary axis", True, True, 0.0),  # a capacitor: PR, not stable
        (asc(1, 1, 1), asc(1, 0, 1), r"a pole on the imaginary axis at 0.1592 Hz", True, False, 1.0),  # Re Z = 1
        ([0, 1], asc(1, 0, 1), r"a pole on the imaginary axis at 0.1592 Hz", True, True, 0.0),  # lossless
        ([1], asc(1, 0, 1), r"a pole on the imaginary axis", False, False, None),  # Re Z = 1/(1 - w^2)
        ([1], asc(1, -1), r"the closed loop is unstable \(denominator not Hurwitz\)", False, False, None),
    ],
)
def test_poles_on_the_axis_are_not_stable(num, den, reason, nonneg, touches, min_re):
    c = certify(num, den)
    assert not c.stable and not c.passive
    assert re_match(reason, c.reason), c.reason
    assert (c.nonnegative_real_part, c.touches_zero) == (nonneg, touches)
    assert_margin_agrees(c)
    if min_re is not None:
        assert c.min_re_z == min_re
    v = reference(num, den)
    assert (v.stable, v.nonnegative_real_part, v.touches_zero) == (False, nonneg, touches)


# ---------------------------------------------------------------- input validation


@pytest.mark.parametrize(
    ("num", "den", "match"),
    [
        ([1.0], [], r"certify: denominator is empty"),
        ([], [1.0], r"certify: numerator is empty; .*\[0\] for the zero polynomial"),
        ([1.0], [0, 0.0, Fraction(0)], r"denominator is the zero polynomial"),
        ([1.0], [1.0, math.nan], r"denominator coefficient 1 is non-finite \(nan\)"),
        ([math.inf], [1.0], r"numerator coefficient 0 is non-finite \(inf\)"),
        ([1.0], [1.0, -math.inf], r"non-finite \(-inf\)"),
        ([1.0], [np.float32("nan"), 1.0], r"non-finite"),
        ([True], [1.0], r"numerator coefficient 0 must be a real number \(float, int or Fraction\), got bool True"),
        ([1.0], [1, np.bool_(True)], r"got bool"),
        ([1.0], [1.0, 1j], r"must be a real number .*got complex"),
        (["1"], [1.0], r"must be a real number .*got str '1'"),
        ([None], [1.0], r"got NoneType"),
        (1.0, [1.0], r"certify: numerator must be a sequence of coefficients"),
    ],
)
def test_bad_input_is_a_parameter_error(num, den, match):
    with pytest.raises(ParameterError, match=match):
        certify(num, den)
    with pytest.raises(ParameterError, match=match):
        certify(num, den, margin=False)


def test_leading_zeros_are_trimmed_exactly():
    base = certify(asc(1, 1), asc(1, 2, 1))
    assert certify([1, 1, 0, 0.0, Fraction(0)], [1, 2, 1, 0.0, Q(0)]) == base
    # -s written with a zero s^2 term is still improper of degree 1, over a constant
    c = certify([0, -1, 0.0], [1, 0.0])
    assert not c.passive and re_match("negative residue", c.reason)
    # a subnormal leading coefficient is not zero: kept exactly, so +-1e-320 s^2 makes Z improper
    c = certify([1, 1, 1e-320], [1, 1])
    assert c.passive and re_match(r"and Z ~ 1e-320 s at infinity", c.reason), c.reason
    c = certify([1, 1, -1e-320], [1, 1])
    assert not c.passive and re_match(r"Z ~ -1e-320 s at infinity, a pole with a negative residue", c.reason)


BASES = [  # (num, den) with a clear verdict, a touching one, and an improper one
    (asc(1, 1), asc(1, 2, 1)),
    ([1], asc(1, 1, 1)),
    (asc(1, 0, 1), asc(1, 2, 1)),  # r = (1 - x)^2: touches at 1 rad/s
    (asc(1, 1, 1), asc(1, 1)),
    (asc(1, 1, 1, 1), asc(1, 1, 1)),
]


@pytest.mark.parametrize(("num", "den"), BASES)
@pytest.mark.parametrize(
    ("kn", "kd"), [(-664, -664), (997, -997), (-997, 997), (997, 997), (-1000, 0), (0, -1000)], ids=str
)
def test_extreme_scales_change_nothing(num, den, kn, kd):
    """num * 2^kn and den * 2^kd (2^-664 ~ 1e-200, 2^997 ~ 1e300): Z scales by 2^(kn-kd), the verdict not at all."""
    base = certify(num, den)
    c = certify([math.ldexp(x, kn) for x in num], [math.ldexp(x, kd) for x in den])
    assert (c.passive, c.stable, c.nonnegative_real_part, c.touches_zero) == (
        base.passive, base.stable, base.nonnegative_real_part, base.touches_zero
    )
    assert_margin_agrees(c)
    expected = base.min_re_z * 2.0 ** (kn - kd) if abs(kn - kd) < 1000 else None
    if expected is not None and math.isfinite(expected) and expected != 0:
        assert c.min_re_z == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("e", [-300, -40, 40, 300])
@pytest.mark.parametrize(("num", "den"), BASES)
def test_frequency_scaling_changes_nothing(num, den, e):
    """Z(s / 2^e): coefficients c_k 2^(-k e); the margin moves to 2^e times the frequency, exactly."""
    base = certify(num, den)
    c = certify([Q(x) / Q(2) ** (k * e) for k, x in enumerate(num)], [Q(x) / Q(2) ** (k * e) for k, x in enumerate(den)])
    assert (c.passive, c.nonnegative_real_part, c.touches_zero) == (base.passive, base.nonnegative_real_part, base.touches_zero)
    assert_margin_agrees(c)
    assert c.min_re_z == pytest.approx(base.min_re_z, rel=1e-9, abs=1e-300)
    if 0 < base.min_re_z_hz < math.inf:
        assert c.min_re_z_hz == pytest.approx(math.ldexp(base.min_re_z_hz, e), rel=1e-9)


def test_scales_from_the_issue():
    """1e-200 everywhere, and 1e300 / 1e-300 mixed, used to raise ZeroDivisionError or report inf."""
    c = certify([1e-200, 1e-200], [1e-200, 1e-200, 1e-200])  # (1 + s)/(1 + s + s^2), Re Z = 1/|D|^2
    assert c.passive and c.min_re_z == 0.0 and c.min_re_z_hz == math.inf
    # Z = (1e300 + 1e-300 s)/(1e-300 + 1e300 s): Re Z falls from 1e600 at 0 to 1e-600 at infinity
    c = certify([1e300, 1e-300], [1e-300, 1e300])
    assert c.passive and c.min_re_z_hz == math.inf
    assert c.min_re_z == 5e-324  # below the float range, positive: never rounded to 0
    c = certify([-1e300, 1e-300], [1e-300, 1e300])  # Re Z(0) = -1e600: saturates
    assert not c.passive and c.min_re_z == -math.inf and c.min_re_z_hz == 0.0


def test_ints_above_2_53_and_fractions_are_exact():
    # r = (1 - eps - x)(1 - x) with eps = 2^-70: negative between 1 - eps and 1, unless eps rounds away
    eps = Fraction(1, 2**70)
    assert not certify([1 - eps, 0, 1], asc(1, 2, 1)).passive
    assert certify([float(1 - eps), 0, 1], asc(1, 2, 1)).passive  # float rounds 1 - 2^-70 to 1: touches
    big = 2**70
    assert not certify([big - 1, 0, big], [big, 2 * big, big]).passive  # the same Z times 2^70, as ints
    assert certify([float(big - 1), 0, float(big)], [big, 2 * big, big]).passive
    assert certify([Q(big - 1), 0, big], [big, 2 * big, big]) == certify([big - 1, 0, big], [big, 2 * big, big])
    # ints beyond the float range
    c = certify([10**400], [1, 1])
    assert c.passive and c.min_re_z == 0.0
    c = certify([10**400, 1], [1, 1])  # Re Z = (1e400 + w^2)/(1 + w^2): from 1e400 down to 1
    assert c.passive and c.min_re_z == 1.0 and c.min_re_z_hz == math.inf
    assert certify(np.array([1, 1], dtype=np.int64), np.array([1.0, 2.0, 1.0], dtype=np.float32)).passive


def test_is_hurwitz_takes_ints_and_fractions_exactly():
    # s^3 + a s^2 + b s + c is Hurwitz iff a b > c: a = b = 2^30, c = 2^60 - 1 (float rounds c to 2^60)
    assert is_hurwitz([2**60 - 1, 2**30, 2**30, 1])
    assert not is_hurwitz([float(2**60 - 1), 2**30, 2**30, 1])
    assert is_hurwitz([Fraction(1, 3), 1, 1]) and not is_hurwitz([Fraction(-1, 3), 1, 1])
    assert is_hurwitz([1e-200, 2e-200, 1e-200]) and is_hurwitz([1e300, 1e-300])
    assert is_hurwitz([10**400, 1]) and is_hurwitz([2.0, 0.0, 0])  # a non-zero constant: no roots
    assert not is_hurwitz([0]) and not is_hurwitz([0, 1])
    with pytest.raises(ParameterError, match=r"is_hurwitz: den is empty"):
        is_hurwitz([])
    with pytest.raises(ParameterError, match=r"is_hurwitz: den coefficient 1 must be a real number .*bool"):
        is_hurwitz([1, True])
    with pytest.raises(ParameterError, match=r"is_hurwitz: den coefficient 0 is non-finite"):
        is_hurwitz([math.nan, 1])


def test_nonnegative_on_interval_takes_ints_and_fractions_exactly():
    n = 2**60 + 1
    assert nonnegative_on_interval([-n, 1], n) == (True, False)  # x - n >= 0 on [n, inf)
    assert nonnegative_on_interval([-n, 1], float(n)) == (False, False)  # lo rounded to 2^60: r(lo) = -1
    assert nonnegative_on_interval([Fraction(-1, 3), 1], Fraction(1, 3), Fraction(2, 3)) == (True, False)
    assert nonnegative_on_interval([Fraction(1, 9), Fraction(-2, 3), 1], 0, 1) == (True, True)  # (x - 1/3)^2
    assert nonnegative_on_interval([1e-300, -2e-300, 1e-300], 0, math.inf) == (True, True)  # 1e-300 (x - 1)^2
    assert nonnegative_on_interval([10**400, -(2 * 10**400), 10**400]) == (True, True)
    with pytest.raises(ParameterError, match=r"nonnegative_on_interval: r is empty"):
        nonnegative_on_interval([])
    with pytest.raises(ParameterError, match=r"nonnegative_on_interval: lo is non-finite"):
        nonnegative_on_interval([1], math.nan)
    with pytest.raises(ParameterError, match=r"nonnegative_on_interval: hi must be a real number .*bool"):
        nonnegative_on_interval([1], 0, True)
    with pytest.raises(ParameterError, match=r"lo > hi; swap them"):
        nonnegative_on_interval([1], Fraction(2), 1)


# ----------------------------------------------------------- the mpmath reference


def test_500_random_impedances_agree_with_a_50_digit_reference():
    """Verdict, stability, Re Z >= 0 and touching on 500 seeded cases, proper and improper, degree <= 12."""
    kinds, disagree = Counter(), []
    for i, (family, num, den) in enumerate(cases(500, seed=8)):
        v = reference(num, den)
        # the same values as Fractions, floats (dyadic, so exact) or gmpy2 rationals
        conv = (lambda x: x, float, Q)[i % 3]
        c = certify([conv(x) for x in num], [conv(x) for x in den])
        got = (c.passive, c.stable, c.nonnegative_real_part, c.touches_zero)
        want = (v.passive, v.stable, v.nonnegative_real_part, v.touches_zero)
        if got != want:
            disagree.append((family, num, den, got, want))
        assert_margin_agrees(c)
        rel = (len(den) - 1) - (len(num) - 1)
        kinds.update(
            {
                "passive": v.passive, "not passive": not v.passive, "unstable": not v.stable,
                "touching": v.touches_zero and v.stable, "Z(0) = 0": num[0] == 0 and v.passive,
                "fails only at infinity": v.stable and v.nonnegative_real_part and not v.at_infinity_ok,
                "improper passive": rel == -1 and v.passive, f"relative degree {max(-2, min(rel, 2))}": True,
            }
        )
    assert not disagree, disagree[:5]
    # the boundary cases the families are there for did occur
    for kind, at_least in [
        ("passive", 150), ("not passive", 150), ("unstable", 50), ("touching", 50), ("Z(0) = 0", 40),
        ("fails only at infinity", 20), ("improper passive", 10), ("relative degree -2", 10),
        ("relative degree -1", 30), ("relative degree 0", 30), ("relative degree 1", 30), ("relative degree 2", 30),
    ]:
        assert kinds[kind] >= at_least, (kind, kinds)


# --------------------------------------------------------------- margin property


@hs.composite
def near_boundary_impedances(draw):
    """Hurwitz D; N from D's even and odd parts (touching or Z(0) = 0), a random part, a pole at infinity,
    and a dyadic nudge of one coefficient as small as 2^-60, so that Re Z < 0 can be very narrow."""
    small = hs.integers(-6, 6).map(Fraction)
    factors = draw(hs.lists(hs.tuples(hs.integers(1, 6), hs.integers(1, 6), hs.booleans()), min_size=1, max_size=4))
    den = [Fraction(1)]
    for a, b, quad in factors:
        den = mul(den, [Fraction(a), Fraction(b), Fraction(1)] if quad else [Fraction(a), Fraction(1)])
    c_even, c_odd = draw(hs.integers(0, 3)), draw(hs.integers(0, 3))
    num = [c_even * x + c_odd * y for x, y in zip(even_part(den), odd_part(den))]
    extra = draw(hs.lists(small, max_size=len(den)))
    num = [x + (extra[i] if i < len(extra) else 0) for i, x in enumerate(num)] if draw(hs.booleans()) else num
    if draw(hs.booleans()):  # + c s: improper, residue of either sign
        c = draw(small)
        num = [x + y for x, y in zip(num + [Fraction(0)], [Fraction(0)] + [c * d for d in den])]
    i = draw(hs.integers(0, len(num) - 1))
    num[i] += draw(hs.sampled_from([-1, 1])) * Fraction(1, 2 ** draw(hs.integers(0, 60)))
    return num, den


@settings(derandomize=True, max_examples=300, deadline=None)
@given(z=near_boundary_impedances())
def test_margin_never_contradicts_the_verdict(z):
    num, den = z
    c = certify(num, den)
    assert_margin_agrees(c)
    if not c.nonnegative_real_part:
        assert c.min_re_z < 0
        if c.stable and "infinity" not in c.reason:
            assert re_match(r"not passive: Re Z < 0, min -", c.reason), c.reason
    quick = certify(num, den, margin=False)
    assert (quick.passive, quick.stable, quick.nonnegative_real_part, quick.touches_zero) == (
        c.passive, c.stable, c.nonnegative_real_part, c.touches_zero
    )


def test_margin_of_a_dip_too_narrow_for_floats():
    """A real case (cpid at KDo = 4.8e-63) where the float search missed Re Z < 0 below 0.024 Hz:
    it used to say "not passive: Re Z < 0, min 0 N m s/rad at 0 Hz"."""
    r_touch = asc(1, 0, 1)  # the touching case, nudged down by 2^-80: Re Z < 0 on a 2^-40 wide band
    c = certify([r_touch[0] - Fraction(1, 2**80)] + r_touch[1:], asc(1, 2, 1))
    assert not c.passive and c.min_re_z < 0 and c.min_re_z_hz == pytest.approx(1 / (2 * math.pi), rel=1e-6)
    plant = Plant(inertia=1.0, damping=6.283185307179586, stiffness=157.91367041742973)
    gains = CPIDGains(KPo=1.0, KIo=0.25, KDo=4.8121982068730354e-63, KPi=2.0, KIi=0.5)
    c = certify_controller(get_controller("cpid"), plant, gains)
    assert not c.passive and c.stable
    # Re Z = r/|D|^2 reaches -0.15623 at 0.01578 Hz (mpmath, 80 digits, on a 4000-point grid below the root)
    assert c.min_re_z == pytest.approx(-0.15623, rel=1e-3)
    assert c.min_re_z_hz == pytest.approx(0.0158, rel=0.05)
    assert re_match(r"not passive: Re Z < 0, min -0.156", c.reason)
