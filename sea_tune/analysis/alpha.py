"""The exact marginal gain alpha of a DOB or AF add-on.

For a DOB or AF around any inner controller the characteristic polynomial
does not depend on alpha and the numerator of Z is affine in it, so the
positive-real test polynomial is ``a(x) - alpha b(x)`` and the marginal gain
is the largest alpha that keeps it non-negative on ``[0, inf)``, decided
exactly (:func:`sea_tune.exact.passivity.largest_nonnegative_shift`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import UnattainableTargetError
from ..exact.passivity import certify, largest_nonnegative_shift
from ..exact.poly import psub, re_product_conj
from ..exact.rational import Q, QPoly, to_exact
from ..model.controllers import Addon, ClosedLoopPolys, ExactPlant, closed_loop_polys, exact_gains, gains_mapping
from ..model.gains import AddonGains, Gains
from ..model.implementation import Implementation
from ..model.plant import Plant
from ..model.problem import Problem
from .sampled import SampledLoop
from .search import brentq


def alpha_max(addon: Addon, plant: Plant, inner: Gains, filter_hz: float) -> float:
    """Largest add-on gain alpha that keeps the apparent impedance passive.

    ``alpha_max = inf { a(x)/b(x) : x >= 0, b(x) > 0 }``, estimated from the
    stationary points of ``a/b`` and the limits at 0 and infinity, then
    confirmed with the exact test just below and just above it.

    Parameters
    ----------
    addon : Addon
        A DOB or AF controller.
    plant : Plant
    inner : Gains
        Gains of the inner controller.
    filter_hz : float
        Add-on filter cut-off, Hz.

    Raises
    ------
    UnattainableTargetError
        If the inner loop is unstable or not passive, so no alpha >= 0 works.
    """
    a, b, p0, _ = alpha_polys(addon, plant, gains_mapping(inner), filter_hz)
    cert0 = certify(p0.z_num, p0.char)
    if not cert0.passive:
        raise UnattainableTargetError(
            f"{addon.inner.name} is not passive on its own ({cert0.reason}); "
            f"no alpha >= 0 makes {addon.name} passive: retune the inner controller"
        )
    return largest_nonnegative_shift(a, b)


def alpha_polys(addon: Addon, plant: Plant, inner: Mapping[str, Any], filter_hz: float) -> tuple[QPoly, QPoly, ClosedLoopPolys, ClosedLoopPolys]:
    """``Re[N D*] = a(x) - alpha b(x)`` of an add-on, exactly, and its closed loops at alpha = 0 and 1.

    DOB and AF leave the characteristic polynomial alone and make Z's
    numerator affine in alpha; both facts are checked exactly.
    """
    ep = ExactPlant(plant)

    def polys(alpha: int) -> ClosedLoopPolys:
        g = {"inner": exact_gains(inner), "alpha": Q(alpha), "filter_hz": Q(filter_hz)}
        return closed_loop_polys(addon.law(ep, g), ep.inertia, ep.damping, ep.stiffness)

    p0, p1 = polys(0), polys(1)
    if to_exact(p0.char) != to_exact(p1.char):
        raise AssertionError("internal: add-on closed-loop denominator depends on alpha")  # pragma: no cover
    a = to_exact(re_product_conj(p0.z_num, p0.char))
    b = to_exact(psub(a, re_product_conj(p1.z_num, p0.char)))
    return a, b, p0, p1


def alpha_max_sampled(addon: Addon, problem: Problem, inner: Gains, filter_hz: float, impl: Implementation, *, rtol: float = 1e-7) -> float:
    """Largest alpha for which the sampled loop is stable and Z passive on the certified band, proved.

    The discrete DOB's characteristic polynomial depends on alpha (its
    nominal model no longer cancels), so alpha is found by bisection: a float
    estimate of where the smallest ``Re Z`` on the band crosses zero (or the
    loop loses stability) places the first trials, and every verdict that
    moves the bracket is proved (:meth:`SampledLoop.passivity`). The answer
    is proved passive; ``alpha (1 + rtol)`` is proved not passive (or unstable,
    or it is 1). An undecided proof counts as "not passive", so the answer can
    only err low.

    Raises
    ------
    UnattainableTargetError
        If the loop is not passive even at alpha = 0.
    """
    band = (0.0, impl.passivity_hz)

    def loop(alpha: float) -> SampledLoop:
        return SampledLoop(addon, problem, AddonGains(inner=inner, alpha=alpha, filter_hz=filter_hz), impl)

    def proved(alpha: float) -> bool:
        lp = loop(alpha)
        return bool(lp.stable and lp.certify_re_z(*band).ok)

    def float_margin(alpha: float) -> float:
        lp = loop(alpha)
        p = lp.poles()
        if p.size and np.max(p.real) >= 0:
            return -1.0
        return lp.min_re_z(*band)[0]

    if not proved(0.0):
        raise UnattainableTargetError(
            f"{addon.inner.name} is not passive on its own on the sampled loop ({loop(0.0).passivity(band).reason}); "
            f"no alpha >= 0 makes {addon.name} passive: retune the inner controller"
        )
    if float_margin(1.0) > 0 and proved(1.0):
        return 1.0
    # the float estimate of the crossing places the proofs: passive just below it, not just above
    a = _float_crossing(float_margin)
    lo, hi = 0.0, 1.0  # proved passive at lo; not proved passive at hi
    for step in (rtol / 2, 1e-5, 1e-3, 1e-1):
        trial = a * (1 - step)
        if proved(trial):
            lo = trial
            break
        hi = trial
    above = lo * (1 + rtol)
    if above < hi and not proved(above):
        hi = above
    while hi - lo > rtol * hi:  # only when the float estimate was off
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if proved(mid) else (lo, mid)
    return lo


#: the float crossing's absolute tolerance in alpha (alpha <= 1): well inside the proofs' rtol
CROSSING_XTOL = 1e-12


def _float_crossing(margin: Callable[[float], float]) -> float:
    """Where the float margin (smallest Re Z on the band, -1 if unstable) of a loop at alpha crosses zero on ``[0, 1]``.

    Brent's method on the bracket: about 10 evaluations of the dense min Re Z
    where a bisection to the same tolerance takes 40 (a monotone margin, as
    an add-on's is, has the one crossing). A margin of one sign at both ends
    gives that end: 0 if not positive at 0, else 1.
    """
    seen: dict[float, float] = {}

    def once(x: float) -> float:  # the ends are asked again by brentq
        if x not in seen:
            seen[x] = margin(x)
        return seen[x]

    if once(0.0) <= 0:
        return 0.0
    if once(1.0) > 0:
        return 1.0
    return brentq(once, 0.0, 1.0, xtol=CROSSING_XTOL)
