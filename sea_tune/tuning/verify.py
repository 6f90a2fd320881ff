"""Verification of a tuned answer: every constraint decided on its band, and stability.

On the ideal model each constraint is a polynomial inequality in ``x = w^2``
decided exactly (Sturm). On the implementation model each is an inequality
between products of entire functions of ``theta = w T`` (see
:func:`~sea_tune.tuning.formulation.sampled_quantities`), proved with ball
arithmetic on its band (:func:`sea_tune.exact.interval.certify_nonnegative`);
stability is the exact discrete-time test, in every scenario.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.metrics import total_noise_rms
from ..analysis.sampled import SampledLoop
from ..analysis.series import make_expansion
from ..design.rules import closed_loop
from ..exact.interval import arb_of, certify_nonnegative
from ..exact.sign import is_hurwitz, nonnegative_on_interval
from ..exact.poly import Poly, peval, psub
from ..exact.rational import Q, to_exact
from ..exact.roots import ratio_extrema
from ..model.gains import Gains
from ..units import TWO_PI
from .formulation import Constraint, Resolved, sampled_quantities, x_polys


@dataclass(frozen=True)
class Check:
    """Outcome of the exact check of one constraint.

    ``slack`` is the normalised distance to the bound (>= 0 when met; for a
    passivity constraint the minimum of ``cos(phase Z)``); ``violations`` are
    frequencies (Hz) where it is violated, for the next round of the grid.
    """

    name: str
    ok: bool
    slack: float
    violations: tuple[float, ...]


def verify(con: Constraint, xp_exact: Mapping[str, Poly]) -> Check:
    """Decide one constraint exactly on its band, and measure its slack."""
    a, b = (to_exact(p) for p in con.polys(xp_exact))
    qc = Q(con.c)
    p = psub(a, [qc * x for x in b]) if con.sense == ">=" else psub([qc * x for x in b], a)
    x_lo, x_hi = (TWO_PI * con.lo_hz) ** 2, (TWO_PI * con.hi_hz) ** 2
    if con.point:
        ok = peval(to_exact(p), Q(x_lo)) >= 0
    else:
        ok = nonnegative_on_interval(p, x_lo, None if math.isinf(x_hi) else x_hi)[0]
    slack, worst = _slack(con, a, b, xp_exact, x_lo, x_hi)
    viol = () if ok else tuple(math.sqrt(x) / TWO_PI for x in worst if x > 0 and math.isfinite(x))
    return Check(con.name, bool(ok), slack, viol)


def _slack(con: Constraint, a: Poly, b: Poly, xp: Mapping[str, Poly], x_lo: float, x_hi: float) -> tuple[float, list[float]]:
    """Normalised slack on the band and the points where the ratio is worst (floats)."""
    if con.point:
        r = float(peval(a, Q(x_lo))) / float(peval(b, Q(x_lo)))
        return (r / con.c - 1.0) if con.sense == ">=" else (1.0 - r / con.c), [x_lo]
    if con.passivity_like:
        # Re Z / |Z| = cos(phase Z), taken at the stationary points of Re Z (where a touching
        # minimum of Re Z sits); an estimate for reporting slack and binding, not for the verdict
        cands = ratio_extrema(a, b)
        vals = []
        for val, x in cands:
            if not (x_lo <= x <= x_hi):
                continue
            zn = _ratio_at(xp["zn2"], xp["zd2"], x)
            re = val - con.c
            vals.append((re / math.sqrt(zn) if zn > 0 else math.copysign(math.inf, re), x))
        if not vals:
            return math.inf, []
        m = min(v for v, _ in vals)
        return m, [x for v, x in vals if v < 0]
    cands = [(val, x) for val, x in ratio_extrema(a, b) if x_lo <= x <= x_hi]
    for x in (x_lo, x_hi):
        if math.isfinite(x) and x > 0:
            cands.append((_ratio_at(a, b, x), x))
    if not cands:
        return math.inf, []
    if con.sense == ">=":
        m = min(v for v, _ in cands)
        return m / con.c - 1.0, [x for v, x in cands if v < con.c]
    m = max(v for v, _ in cands)
    return 1.0 - m / con.c, [x for v, x in cands if v > con.c]


def _ratio_at(a: Poly, b: Poly, x: float) -> float:
    if math.isinf(x):
        return float("nan")
    qx = Q(x)
    den = peval(to_exact(b), qx)
    return float(peval(to_exact(a), qx) / den) if den != 0 else math.inf


def check_all(r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
    """Exact (or, on the sampled loop, proved) check of every constraint and of stability, for numeric gains."""
    if r.model == "implementation":
        return _check_sampled(r, gains)
    cl = r.controller.closed_loop(r.problem.plant, gains, exact=True)
    stable = is_hurwitz(cl.h_den)
    xp = x_polys(cl, r.controller.sensors)
    checks = [verify_integral(c, r, gains) if c.integral else verify(c, xp) for c in r.constraints if c.name != "bandwidth_eq"]
    return checks, stable


def verify_integral(con: Constraint, r: Resolved, gains: Gains, loop: Any = None) -> Check:
    """``noise_rms``: the total RMS noise of the report (its adaptive integral, not the NLP's fixed nodes) against the bound.

    ``loop`` is the nominal loop on the problem's model, built here if not
    given. Not a proof: a numerical integral to about 1e-9 relative, far
    inside the NLP's margin :attr:`~sea_tune.tuning.tolerances.Tolerances.quadrature`.
    """
    if loop is None:
        loop = closed_loop(r.controller, r.problem, gains)  # the float loop of either model
    sig = {s: r.problem.sensors.sigma(s) for s in loop.T}
    total = total_noise_rms(loop.noise_rms(r.problem.analysis.noise_band_hz, sig))
    bound = math.sqrt(con.c)
    return Check(con.name, bool(total <= bound), 1.0 - total * total / con.c, ())  # normalised like the others: c is the bound squared


# ------------------------------------------------------------ sampled loop

#: proofs that need more than this many expansions count as not met (reported, never guessed)
PROOF_BUDGET = 3000


def _check_sampled(r: Resolved, gains: Gains, *, prove: bool = True) -> tuple[list[Check], bool]:
    """Stability exactly; every constraint screened on a dense float grid, then (if all pass) proved.

    A candidate that fails the screen is not worth a proof: its checks carry
    the screen's verdict, slack and violating frequencies (every local
    minimum below the bound, so that one round of cuts covers them all).
    """
    loops = [SampledLoop(r.controller, sc.problem, gains) for sc in r.scenarios]
    stable = all(lp.stable for lp in loops)
    ref = SampledLoop(r.controller, r.problem, r.tracking_gains or r.reference_gains)
    cons = [c for c in r.constraints if c.name != "bandwidth_eq" and not c.integral]
    targets = {c.name: (loops if c.every_scenario else loops[:1]) for c in cons}
    screens = {c.name: [_screen(c, lp, ref) for lp in targets[c.name]] for c in cons}
    checks = [_merge(c.name, screens[c.name]) for c in cons]
    checks += [verify_integral(c, r, gains, loops[0]) for c in r.constraints if c.integral]
    if r.spec.delay_margin_ms is not None:
        checks.append(_delay_margin(r, loops[0]))
    if not prove or not stable or not all(c.ok for c in checks):
        return checks, stable
    out = []
    for c, chk in zip(cons, checks):
        proofs = [verify_sampled(c, lp, ref, screen=sc) for lp, sc in zip(targets[c.name], screens[c.name])]
        out.append(_merge(c.name, proofs))
    return out + checks[len(cons):], stable


def _merge(name: str, results: list[Check]) -> Check:
    """One check from a constraint's checks in several scenarios: met in all, the worst slack, every violation."""
    worst = min(results, key=lambda c: c.slack)
    return Check(name, all(c.ok for c in results), worst.slack, tuple(sorted({f for c in results for f in c.violations})))


def _sense_sign(con: Constraint) -> int:
    return 1 if con.sense == ">=" else -1


#: the float screen flags a point only below ``-SCREEN_RTOL`` times the size of the terms (rounding is not a violation)
SCREEN_RTOL = 1e-9
#: cuts per constraint and round from the screen: its worst local minima
SCREEN_CUTS = 8


def _dense_theta(lo: float, hi: float) -> np.ndarray:
    """The screen's grid: linear, and logarithmic from 1e-4 of the band up (below that, quantities that
    vanish at DC lose their digits to cancellation in floats; the proof covers it with the exact DC value)."""
    th = np.unique(np.concatenate([np.linspace(lo, hi, 1201), lo + (hi - lo) * np.logspace(-4, 0, 400)]))
    return th[th > 0]  # w = 0 itself is decided exactly by the proof (0/0 in floats for what vanishes there)


def _quantities_fn(con: Constraint, loop: SampledLoop, ref: SampledLoop) -> Any:
    dc = loop._exact_fractions_at_dc("H")
    uses_ref = isinstance(con.extra_a, str) or isinstance(con.extra_b, str)

    def quantities(th: np.ndarray) -> dict[str, np.ndarray]:
        w = th / loop.period_s
        return sampled_quantities(loop.fractions(w), (float(dc[0]), float(dc[1])), np.conj, ref.fractions(w) if uses_ref else None)

    return quantities


def _screen(con: Constraint, loop: SampledLoop, ref: SampledLoop) -> Check:
    """The constraint on a dense float grid of its band, each local minimum refined by golden section.

    Returns the verdict, the slack and the worst violating local minima (Hz).
    A sharp resonance can dip between grid points; the refinement finds its
    bottom, so that a candidate the screen passes rarely fails its proof, and
    the cuts land on the violation itself.
    """
    scale = TWO_PI * loop.period_s
    lo, hi = con.lo_hz * scale, con.hi_hz * scale
    quantities = _quantities_fn(con, loop, ref)
    sign = _sense_sign(con)

    def measure(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(normalised slack, violated) at ``th``."""
        q = quantities(th)
        a, b = (x.real for x in con.quantities(q))
        bad = sign * (a - con.c * b) < -SCREEN_RTOL * (np.abs(a) + con.c * np.abs(b))
        if con.passivity_like:  # cos(phase Z), shifted by the margin: (Re Z - m)/|Z|
            v = (a - con.c * b) / np.sqrt(np.maximum(q["zn2"].real * b, 1e-300))
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = a / b
            v = np.nan_to_num(ratio / con.c - 1.0 if con.sense == ">=" else 1.0 - ratio / con.c, nan=np.inf)
        return v, bad

    if con.point:
        th = np.array([lo])
        v, bad = measure(th)
    else:
        th = _dense_theta(lo, hi)
        v, bad = measure(th)
        left = np.concatenate([[np.inf], v[:-1]])
        right = np.concatenate([v[1:], [np.inf]])
        idx = np.flatnonzero((v <= left) & (v <= right))
        idx = idx[np.argsort(v[idx])][:SCREEN_CUTS]
        if idx.size:
            t_ref = _golden(lambda t: measure(t)[0], th[np.maximum(idx - 1, 0)], th[np.minimum(idx + 1, th.size - 1)])
            v_ref, bad_ref = measure(t_ref)
            th, v, bad = np.concatenate([th, t_ref]), np.concatenate([v, v_ref]), np.concatenate([bad, bad_ref])
    slack = float(np.min(v))
    viol: tuple[float, ...] = ()
    if np.any(bad):
        ib = np.flatnonzero(bad)
        order = ib[np.argsort(v[ib])]
        picked: list[float] = []
        for i in order:  # the worst violations, one per dip (2 % apart)
            t = float(th[i])
            if t > 0 and all(abs(t - u) > 0.02 * max(t, u) for u in picked):
                picked.append(t)
            if len(picked) == SCREEN_CUTS:
                break
        if not picked:  # the only violation at w = 0: cut just above it
            picked = [float(np.min(th[th > 0]))]
        viol = tuple(sorted(t / scale for t in picked))
    return Check(con.name, not bool(np.any(bad)), slack, viol)


def _golden(f: Any, a: np.ndarray, b: np.ndarray, iters: int = 30) -> np.ndarray:
    """Vectorised golden-section search for local minima of ``f`` in the brackets ``[a, b]`` (one call per step)."""
    a, b = np.array(a, float), np.array(b, float)
    gr = (math.sqrt(5) - 1) / 2
    for _ in range(iters):
        c, d = b - gr * (b - a), a + gr * (b - a)
        fcd = f(np.concatenate([c, d]))
        left = fcd[: a.size] < fcd[a.size:]
        a, b = np.where(left, a, c), np.where(left, d, b)
    return 0.5 * (a + b)


def verify_sampled(con: Constraint, loop: SampledLoop, ref: SampledLoop, *, screen: Check | None = None) -> Check:
    """Prove ``a - c b`` (or ``c b - a``) ``>= 0`` on the constraint's band for the sampled loop, and measure its slack.

    ``screen`` is the float screen's check (:func:`_screen`), computed here if not given.
    """
    screen = screen if screen is not None else _screen(con, loop, ref)
    sign, cc = _sense_sign(con), arb_of(con.c)
    keys = ("H", "Z", *[f"T:{s}" for s in loop.controller.sensors])
    dc = loop._exact_fractions_at_dc("H")
    dcb = (arb_of(dc[0]), arb_of(dc[1]))
    uses_ref = isinstance(con.extra_a, str) or isinstance(con.extra_b, str)
    loops = [loop, ref] if uses_ref else [loop]

    def combine(frs: Any, conj: Any) -> Any:
        q = sampled_quantities(frs[0], dcb, conj, frs[1] if uses_ref else None)
        a, b = con.quantities(q)
        return sign * (a - cc * b)

    expand = make_expansion(loops, [keys] * len(loops), combine)
    scale = TWO_PI * loop.period_s
    quantities = _quantities_fn(con, loop, ref)

    def values(th: np.ndarray) -> np.ndarray:
        a, b = con.quantities(quantities(th))
        return (sign * (a - con.c * b)).real

    lo, hi = con.lo_hz * scale, con.hi_hz * scale
    if con.point:
        e = expand(lo, lo, lo)
        return Check(con.name, bool(e.coeffs[0].real >= 0), screen.slack, ())
    at0 = None
    if lo == 0.0:  # every quantity is real and even about w = 0: the value there is exact
        exact = [_exact_dc_fractions(lp, keys) for lp in loops]
        q0 = sampled_quantities(exact[0], dc, lambda x: x, exact[1] if uses_ref else None)
        a0, b0 = con.quantities(q0)
        at0 = sign * (a0 - Q(con.c) * b0)
    verdict = certify_nonnegative(expand, values, lo, hi, value_at_lo=at0, even_at_lo=lo == 0.0, budget=PROOF_BUDGET)
    ok = verdict.ok is True
    viol: tuple[float, ...] = ()
    if not ok:
        pts = [verdict.witness, verdict.argmin] if verdict.ok is False else [verdict.argmin]
        viol = tuple(sorted({float(x) / scale for x in pts if x is not None and x > 0} | set(screen.violations)))
    return Check(con.name, ok, screen.slack, viol)


def _exact_dc_fractions(loop: SampledLoop, keys: Any) -> dict[str, tuple[Any, Any]]:
    return {k: loop._exact_fractions_at_dc(k) for k in keys}


def _delay_margin(r: Resolved, loop: SampledLoop) -> Check:
    """``delay_margin_ms``: stable for every whole extra sample of delay up to it (exact), and the margin itself."""
    need = float(r.spec.delay_margin_ms)
    extra = int(math.floor(need * 1e-3 / loop.period_s + 1e-9))
    n = loop.law.delay_samples
    whole = all(loop.stable_with_delay(n + m) for m in range(extra + 1))
    have = loop.margins().delay_ms if loop.stable else 0.0
    ok = bool(whole and have >= need)
    return Check("delay_margin", ok, (have - need) / need, ())
