"""One binomial substitution behind Tustin and Cayley, one discrete characteristic polynomial, one law in two forms.

Each routine is checked against the formula it replaced (written out here as
the reference), on random exact-rational polynomials and, for bit-identity of
the floating-point results, on random floats.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

import sea_tune as st
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.exact.discrete import binomial_substitute, cayley, cayley_delta, delta_power
from sea_tune.exact.poly import padd, peval, pmul, pscale, pshift, trim
from sea_tune.exact.rational import Q
from sea_tune.model.controllers import gains_mapping
from sea_tune.model.implementation import tustin
from sea_tune.model.zoh import discrete_char_poly, zoh_plant, zoh_plant_delta

RNG = random.Random(20240514)


def _rational() -> Any:
    return Q(RNG.randint(-10**6, 10**6), RNG.randint(1, 10**6))


def _float() -> float:
    return RNG.uniform(-1.0, 1.0) * 10.0 ** RNG.randint(-4, 4)


def _polys(make: Any, count: int = 40) -> list[list[Any]]:
    return [[make() for _ in range(RNG.randint(1, 7))] for _ in range(count)]


def old_powers_sum(p: Sequence[Any], pw_a: list[Any], pw_b: list[Any], n: int, coef: Any) -> list[Any]:
    out: list[Any] = [0] * (n + 1)
    for i, c in enumerate(p):
        out = padd(out, pscale(pmul(pw_a[i], pw_b[n - i]), coef(i, c)))
    return out


def old_cayley(p: Sequence[Any], one_p: list[int] = [1, 1]) -> list[Any]:  # noqa: B006 - read only
    n = len(p) - 1
    pw_p, pw_m = [[1]], [[1]]
    for _ in range(n):
        pw_p.append(pmul(pw_p[-1], one_p))
        pw_m.append(pmul(pw_m[-1], [1, -1]))
    return old_powers_sum(p, pw_p, pw_m, n, lambda i, c: c)


def old_tustin(num: Sequence[Any], den: Sequence[Any], T: Any, delta: bool) -> tuple[list[Any], list[Any]]:
    n = len(den) - 1
    c = 2 / T
    zm1, zp1 = ([0, 1], [2, 1]) if delta else ([-1, 1], [1, 1])
    pw_m, pw_p = [[1]], [[1]]
    for _ in range(n):
        pw_m.append(pmul(pw_m[-1], zm1))
        pw_p.append(pmul(pw_p[-1], zp1))

    def sub(p: Sequence[Any]) -> list[Any]:
        out: list[Any] = [0] * (n + 1)
        ci: Any = 1
        for i, pi in enumerate(p):
            out = padd(out, pscale(pmul(pw_m[i], pw_p[n - i]), pi * ci))
            ci = ci * c
        return out

    nz, dz = sub(num), sub(den)
    return [x / dz[-1] for x in nz], [x / dz[-1] for x in dz]


@pytest.mark.parametrize("make", [_rational, _float], ids=["rational", "float"])
def test_cayley_is_the_shared_substitution(make: Any) -> None:
    for p in _polys(make):
        assert cayley(p) == old_cayley(p) == binomial_substitute(p, [1, 1], [1, -1])
        assert cayley_delta(p) == old_cayley(p, [0, 2]) == binomial_substitute(p, [0, 2], [1, -1])


@pytest.mark.parametrize("make", [_rational, _float], ids=["rational", "float"])
@pytest.mark.parametrize("delta", [False, True])
def test_tustin_is_the_shared_substitution(make: Any, delta: bool) -> None:
    T = Q(1, 1000) if make is _rational else 1e-3
    for den in _polys(make, 30):
        if den[-1] == 0:
            continue
        num = [make() for _ in range(RNG.randint(1, len(den)))]
        while len(num) > 1 and num[-1] == 0:
            num.pop()
        got = tustin(num, den, T, delta=delta)
        assert got == old_tustin(num, den, T, delta)
        n, c = len(den) - 1, 2 / T
        zm1, zp1 = ([0, 1], [2, 1]) if delta else ([-1, 1], [1, 1])
        dz = binomial_substitute([d * c**i for i, d in enumerate(den)], zm1, zp1, n)
        if make is _rational:  # c^i by repeated multiplication or by power: the same rational
            nz = binomial_substitute([x * c**i for i, x in enumerate(num)], zm1, zp1, n)
            assert got == ([x / dz[-1] for x in nz], [x / dz[-1] for x in dz])


@pytest.mark.parametrize("name", ["cpid", "fsfm", "pd-dob"])
def test_discrete_char_poly_is_the_loops_characteristic(name: str) -> None:
    prob = st.default_problem()
    loop = SampledLoop(name, prob, st.analytic_gains(name, prob))
    k = prob.plant.stiffness
    for exact, law in ((True, loop._exact_law), (False, loop.law)):
        a, nd, nq = zoh_plant(prob.plant, law.period_s, exact=exact)
        kk = Q(k) if exact else k
        for n in (0, 1, 3):
            old = padd(pshift(pmul(a, law.den), n), padd(pscale(pmul(nd, law.nums["t"]), kk), pmul(nq, law.nums["q"])))
            assert discrete_char_poly(law, (a, nd, nq), kk, n) == old
    law = loop.controller.discrete_law(prob.plant, loop.gains, prob.implementation, delta=True)
    a, nd, nq = zoh_plant_delta(prob.plant, law.period_s)
    old = padd(pmul(pmul(a, law.den), delta_power(law.delay_samples)),
               padd(pscale(pmul(nd, law.nums["t"]), k), pmul(nq, law.nums["q"])))  # the tuner's, in w = z - 1
    assert discrete_char_poly(law, (a, nd, nq), k, delta=True) == old
    assert trim(discrete_char_poly(loop._exact_law, zoh_plant(prob.plant, loop._exact_law.period_s, exact=True), Q(k))) \
        == loop.characteristic()


@pytest.mark.parametrize("name", ["fsft", "fsfm", "cpid", "pd", "mrac", "pd-dob", "fsft-dob", "pd-af", "fsft-af", "cpid-af"])
def test_block_form_read_continuously_is_the_polynomial_law(name: str) -> None:
    """``Controller.continuous_paths`` equals the RST law: d = N_d/(L_f L), t = N_t/L, q = N_q/L, a = N_a/L."""
    prob = st.default_problem().ideal()
    ctrl = st.get_controller(name)
    gains = st.analytic_gains(name, prob)
    paths = ctrl.continuous_paths(prob.plant, gains)
    law = ctrl.law(prob.plant, gains_mapping(gains))
    s = 1j * 2 * np.pi * np.logspace(-1, 3, 25)
    want = {"d": (law.Nd, pmul(law.Lf, law.L)), "t": (law.Nt, law.L), "q": (law.Nq, law.L), "a": (law.Na, law.L)}
    for key, frac in paths.items():
        got = peval(frac.num, s) / peval(frac.den_poly(), s)
        ref = peval(want[key][0], s) / peval(want[key][1], s)
        assert np.allclose(got, ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(ref), initial=1.0)), key
