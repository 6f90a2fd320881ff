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


# ------------------------------------------------------------------ the hold's series near DC


@pytest.mark.parametrize("c, rad", [(5e-7, 0.0), (5e-7, 1e-7), (1e-3, 0.0), (0.1, 0.0), (0.3, 0.01), (0.9, 0.05), (-0.2, 0.0)])
def test_the_holds_coefficients_near_dc_are_tight_and_enclose_the_true_ones(c, rad):
    """The backward recurrence's balls hold the hold's Taylor coefficients, computed two other ways at 300 bits
    (the division, exact enough there, and the power series), and are about as narrow as the centre's ball allows:
    the division at 53 bits had radii of 1e54 at c = 5e-7 (its terms ~1/c^k cancel)."""
    import flint

    from sea_tune.analysis.series import hold_point_series

    acb, n = flint.acb, 12
    old_prec, old_cap = flint.ctx.prec, flint.ctx.cap
    try:
        flint.ctx.cap = n + 2  # as the proofs run it (series._series_cap)
        th = flint.acb_series([acb(flint.arb(c, rad)), 1], prec=n)
        got = hold_point_series(th, n).coeffs()
        flint.ctx.prec = 300
        for x in (c - rad, c, c + rad):
            if x == 0:
                continue
            tx = flint.acb_series([acb(x), 1], prec=n)
            I = acb(0, 1)
            ref = (-((-I * tx).exp() - 1) / (I * tx)).coeffs()
            series = [sum(math.comb(m, k) * acb(x) ** (m - k) * (-I) ** m / math.factorial(m + 1) for m in range(k, 80))
                      for k in range(n)]
            for k in range(n):
                assert got[k].overlaps(ref[k]) and got[k].contains(series[k]), (x, k)
    finally:
        flint.ctx.prec, flint.ctx.cap = old_prec, old_cap
    widest = max(float(g.real.rad()) for g in got)
    assert widest <= max(1e-15, 2 * rad)


def test_the_split_polynomial_bound_is_below_the_polynomial_and_proves_what_the_crude_one_cannot():
    import flint

    from sea_tune.exact.interval import _polynomial_bound, _split_polynomial_bound

    a = [13.0, 1.77e3, 1.49e5, 2e6, 3e9]  # positive on the interval, but its cubic term outweighs the crude bound
    e = Expansion([flint.acb(x) for x in a], None)
    r, m = 8.6e-3, flint.arb(0)
    assert not _polynomial_bound(e, r) >= m
    low = _split_polynomial_bound(e, r, m)
    t = np.linspace(-r, r, 20001)
    true_min = np.polyval(a[::-1], t).min()
    assert low is not None and 0 <= float(low.mid()) <= true_min
    # below m somewhere: never proved
    assert _split_polynomial_bound(e, r, flint.arb(true_min + 1e-6)) is None


def test_a_sampled_response_asks_for_its_own_fraction_only():
    import sea_tune as st
    from sea_tune.analysis.sampled import SampledLoop

    prob = st.default_problem()
    loop = SampledLoop("cpid", prob, st.analytic_gains("cpid", prob))
    w = np.linspace(1.0, 3000.0, 97)
    every = loop.fractions(w)
    for key in ("H", "Z", *[f"T:{s}" for s in loop.controller.sensors]):
        only = loop.fractions(w, (key,))
        assert list(only) == [key]
        assert np.array_equal(only[key][0], every[key][0]) and np.array_equal(only[key][1], every[key][1])
    assert np.array_equal(loop.Z(w), every["Z"][0] / every["Z"][1])


# ------------------------------------------------------------------ the ideal loop's noise RMS


def test_the_ideal_noise_rms_is_quads_to_1e_12():
    from scipy.integrate import quad

    import sea_tune as st
    from sea_tune.analysis import metrics
    from sea_tune.design.rules import closed_loop
    from sea_tune.units import TWO_PI

    prob = st.default_problem().ideal()
    for name in ("pd", "cpid", "fsft-dob"):
        for t in closed_loop(name, prob).T.values():
            for lo, hi in ((0.0, 500.0), (1.0, 200.0)):
                pts = {metrics.peak_gain(t)[1] / TWO_PI, *[10.0**k for k in range(-3, 6)]}
                edges = [lo, *sorted(x for x in pts if lo < x < hi), hi]
                ref = sum(quad(lambda f, t=t: float(t.mag(TWO_PI * f)) ** 2, a, b, limit=200, epsabs=0.0, epsrel=1e-12)[0]
                          for a, b in zip(edges, edges[1:]))
                assert metrics.noise_rms(t, 1.0, (lo, hi)) == pytest.approx(math.sqrt(ref / (hi - lo)), rel=1e-12)


def test_ideal_model_commands_import_no_scipy():
    import subprocess
    import sys

    code = ("import sys, io, contextlib\nfrom sea_tune.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    main(['analyze', '--ideal', '--json'])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_gauss_legendre_nodes_are_numpys_and_shared_read_only():
    from sea_tune.analysis.metrics import gauss_legendre

    x, w = gauss_legendre(16)
    x0, w0 = np.polynomial.legendre.leggauss(16)
    assert np.array_equal(x, x0) and np.array_equal(w, w0)
    assert gauss_legendre(16)[0] is x
    with pytest.raises(ValueError):
        x[0] = 0.0
