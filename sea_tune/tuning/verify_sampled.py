"""Verification on the implementation model: every constraint proved on the sampled loop, in every scenario.

Each constraint is an inequality between products of entire functions of
``theta = w T`` (see :func:`~sea_tune.tuning.constraints.sampled_quantities`),
screened on a dense float grid and then proved with ball arithmetic on its
band (:func:`sea_tune.exact.interval.certify_nonnegative`); stability is the
exact discrete-time test, in every scenario.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.sampled import SampledLoop
from ..analysis.series import make_expansion
from ..analysis.summary import summarize
from ..design.rules import closed_loop
from ..exact.interval import arb_of, certify_nonnegative
from ..exact.rational import Q
from ..model.gains import Gains
from ..units import TWO_PI
from .check import Check, Verification, verify_integral
from .constraints import Constraint, sampled_quantities
from .formulation import Resolved
from .robust import float32_check, stability_margin_check
from .verify_step import step_check

#: proofs that need more than this many expansions count as not met (reported, never guessed)
PROOF_BUDGET = 3000


def check_sampled(r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
    """Stability exactly; every constraint screened on a dense float grid, then (if all pass) proved.

    A candidate that fails the screen is not worth a proof: its checks carry
    the screen's verdict, slack and violating frequencies (every local
    minimum below the bound, so that one round of cuts covers them all).
    """
    loops = [SampledLoop(r.controller, sc.problem, gains) for sc in r.scenarios]
    stable = all(lp.stable for lp in loops)
    refs = _references(r)
    cons = [c for c in r.constraints if not c.equality and not c.integral and not c.timed]
    targets = {c.name: (loops if c.every_scenario else loops[:1]) for c in cons}
    screens = {c.name: [_screen(c, lp, refs(c)) for lp in targets[c.name]] for c in cons}
    checks = [_merge(c.name, screens[c.name]) for c in cons]
    checks += [verify_integral(c, r, gains, loops[0]) for c in r.constraints if c.integral]
    steps = {c.name: c for c in r.constraints if c.timed}  # on the nominal loop; screened here, proved below
    checks += [step_check(c, r, loops[0], prove=False) for c in steps.values()]
    if r.spec.delay_margin_ms is not None:
        checks.append(_delay_margin(r, loops[0]))
    if r.stability_delta > 0 and stable:
        checks.append(stability_margin_check(r, loops))
    if not stable or not all(c.ok for c in checks):
        return checks, stable
    out = []
    for c in cons:
        proofs = [verify_sampled(c, lp, refs(c), screen=sc) for lp, sc in zip(targets[c.name], screens[c.name])]
        out.append(_merge(c.name, proofs))
    if r.float32 and all(c.ok for c in out):  # the gains the firmware holds, proved again (only for an answer)
        checks.append(float32_check(r, gains))
    rest = [step_check(steps[c.name], r, loops[0]) if c.name in steps else c for c in checks[len(cons):]]
    return out + rest, stable


def _references(r: Resolved) -> Any:
    """Each constraint's reference loop: the torque-transfer budgets' design (tracking), or for the impedance excess
    the reference design itself (they differ where only an add-on moves)."""
    ref = SampledLoop(r.controller, r.problem, r.tracking_gains or r.reference_gains)
    same = r.tracking_gains is None or r.tracking_gains == r.reference_gains
    zref = ref if same or not any(c.uses_reference_z for c in r.constraints) else SampledLoop(r.controller, r.problem, r.reference_gains)
    return lambda c: zref if c.uses_reference_z else ref


def screen_binding(r: Resolved, gains: Gains, tol: float = 1e-3) -> list[str]:
    """The constraints met within ``tol`` (normalised slack) on the float screens of the nominal loop, no proofs:
    at the least-violating design of an infeasible problem, the targets the violated one conflicts with."""
    loop = SampledLoop(r.controller, r.problem, gains)
    refs = _references(r)
    out = []
    for c in r.constraints:
        if c.equality or c.integral:
            continue
        chk = step_check(c, r, loop, prove=False) if c.timed else _screen(c, loop, refs(c))
        if chk.slack <= tol:  # at its bound, or (by the elastic slack's rounding) a hair over it
            out.append(c.name)
    return out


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


class SampledVerification(Verification):
    """The implementation model: every constraint proved on the sampled loop, stability exact, in every scenario."""

    def check_all(self, r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
        return check_sampled(r, gains)

    def certify(self, r: Resolved, gains: Gains) -> tuple[Any, Any]:
        loop = closed_loop(r.controller, r.problem, gains)
        return loop.passivity(), summarize(loop, r.problem, prove_bandwidth=True)

    def scenarios(self, r: Resolved, gains: Gains, checks: list[Check] | None = None) -> list[dict[str, Any]]:
        # Re Z >= floor >= 0 proved in every scenario on the certified band (the passivity constraint's check):
        # passive there, proved; the figures then come from the same dense float grid the verdict reports
        # (robust results only: a nominal one's figures stay those of its own passivity proof, as they were)
        proved = r.robustness > 0 and any(c.name == "passivity" and c.ok for c in checks or ()) and all(c.ok for c in checks or ())
        out = []
        for sc in r.scenarios:
            loop = SampledLoop(r.controller, sc.problem, gains)
            if proved and loop.stable:
                m, at = loop.min_re_z(0.0, sc.problem.implementation.passivity_hz)
                passive = True
            else:
                pas = loop.passivity()
                passive, m, at = pas.passive, pas.min_re_z, pas.min_re_z_hz
            out.append({"name": sc.name, "stable": loop.stable, "spectral_radius": loop.spectral_radius(),
                        "max_pole_real_rad_s": None, "passive": passive, "min_re_z": m, "min_re_z_hz": at})
        return out

    def words(self, r: Resolved, cert: Any) -> tuple[str, str]:
        impl = r.problem.implementation
        if r.robustness > 0:
            n = impl.delay_samples
            where = (f"{len(r.scenarios)} scenarios: the nominal plant and every corner of +-{100 * r.robustness:g} % inertia, "
                     f"damping and stiffness, at delay {n} and {n + 1}; spectral radius <= 1 - {r.stability_delta:g}; "
                     "the float32-rounded gains too")
        else:
            where = f"{len(r.scenarios)} scenario(s): {'; '.join(sc.name for sc in r.scenarios)}"
        verified = f"every constraint proved on the sampled loop ({impl.sample_hz:g} Hz, {where})"
        above = "" if cert.first_nonpassive_hz is None else f"; it stops holding at {cert.first_nonpassive_hz:.4g} Hz"
        passive = f"passive on 0-{cert.band_hz[1]:g} Hz (proved{above})" if cert.passive else "not passive (passivity not required)"
        return verified, passive
