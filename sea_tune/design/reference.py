"""Reference designs: what a tuned controller must be no worse than.

The reference is the problem's ``[cpid]`` gains for the cascaded PID (or,
when there are none, the first design of :func:`cpid_rules` that works on the
problem's model: Vallery-style, else derived from the motor inertia, the
target and the natural frequency) and the paper's analytic tuning for every
other controller (a negative ``K_P`` kept, and said what it means:
:func:`softening_note`). The tuner's default budgets come from this same
design, so it is a feasible point of the default spec.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace

import numpy as np

from ..analysis.metrics import bandwidth, resonance_peak_db
from ..analysis.search import brentq
from ..errors import ParameterError, PhysicalLimitError, UnattainableTargetError
from ..model.controllers import Addon, Controller, get_controller
from ..model.gains import AddonGains, CPIDGains, FSFmGains, Gains, TorqueFeedbackGains
from ..model.problem import Problem
from ..units import TWO_PI
from .rules import addon_alpha, addon_spec, analytic_gains, base_controller, closed_loop

#: a robust reference's alpha lies this fraction below the largest passive in every scenario (the marginal alpha
#: is passive with Re Z ~ 1e-7 at its worst corner, which the gains' float32 rounding can undo)
ROBUST_ALPHA_BACKOFF = 1e-3
#: the derived cascaded PID's inner-loop bandwidths, in multiples of max(target, natural frequency), tried in turn
INNER_MULTIPLES = (1.0, 2.0, 4.0, 8.0, 16.0, 0.5)
#: where no rule's design survives every scenario, the inner gain K_Pi of the slowest one is divided by this
#: step (2^(1/8)) up to :data:`BACKOFF_STEPS` times (down to a quarter) until one does (:func:`_backed_off_rules`)
BACKOFF_STEP = 2.0 ** 0.125
BACKOFF_STEPS = 16
#: every mode of a robust design decays by at least this much per sample in every scenario (spectral radius
#: <= 1 - delta): a time constant of at most 1e4 samples (10 s at 1 kHz), ten times slower than the default
#: leaky integrator's own (leak 0.999); a marginal loop (spectral radius 1 - 6e-14) fails it. The reference meets
#: it by construction where the scenarios vary the plant (re-exported by :mod:`sea_tune.tuning.scenarios`)
STABILITY_DELTA = 1e-4


def cpid_rules(problem: Problem) -> Iterator[tuple[CPIDGains, str]]:
    """Starting designs for the cascaded PID with no ``[cpid]`` table, best first, each with its words.

    Vallery's coefficient limits are taken at their maximum, as in the
    paper's Table 2 (``K_Ii = 0.5 K_Pi``, ``K_Io = 0.5 K_Po``, ``K_Pi > j_m``).

    1. *Vallery-style* (the paper's rule): ``K_Pi`` scales with the target as
       in the paper's Table 3 designs (``K_Pi ~ j_m w_BW / 30``, at least
       ``1.5 j_m``); ``K_Po`` and ``K_Do`` then put the ideal loop's bandwidth
       on the target and its resonance peak on PD's analytic peak, as the
       paper tuned its cascaded PID.
    2. *Derived* (also where no Vallery-style design exists: its inner loop,
       at ``K_Pi / j_m`` rad/s, is then far slower than the target, 0.7 Hz for
       a 20 Hz target on a 0.05 kg m^2 motor): the inner velocity PI gets
       ``m`` times the faster of the target and the natural frequency,
       ``K_Pi = m j_m max(w_BW, w_n)`` for ``m`` in :data:`INNER_MULTIPLES` in
       turn (below ``w_n`` the inner loop's damping ``K_Pi / j_m`` is what
       holds the spring's resonance down); the outer PID starts from the
       loop's approximation with an ideal inner loop, second order
       ``w_c^2 = w_n^2 (1 + K_Pi K_Po)`` with ``w_c = w_BW`` above ``w_n``,
       first order ``k K_Po = w_BW`` below it, and ``K_Po``, ``K_Do`` then put
       the ideal loop's bandwidth on the target with a resonance peak of *at
       most* PD's.

    Parameters
    ----------
    problem : Problem
        Designed on its ideal model at its target (``target.bandwidth_hz``, Hz).

    Yields
    ------
    (CPIDGains, str)
        Each design that reaches the target, and where it comes from.
    """
    plant, w_bw = problem.plant, TWO_PI * problem.target.bandwidth_hz
    pd_peak = resonance_peak_db(closed_loop("pd", problem).H)
    at = f"at {problem.target.bandwidth_hz:g} Hz (the problem has no [cpid] gains)"
    kpi = max(1.5 * plant.inertia, plant.inertia * w_bw / 30.0)
    # the outer loop alone would give a bandwidth ~ k KPo / (1 + k KDo)
    x0 = (math.log(w_bw / plant.stiffness * 3.0), math.log(1.0 / plant.stiffness * 10.0))
    found = _outer_fit(problem, kpi, pd_peak, x0, exact_peak=True)
    if found is not None:
        yield found, f"Vallery-style starting gains {at}"
    w_i = max(w_bw, plant.omega_n)  # the inner loop must also damp the spring's resonance
    for m in INNER_MULTIPLES:
        found = _derived_fit(problem, max(1.5 * plant.inertia, m * plant.inertia * w_i), pd_peak)
        if found is not None:
            yield found, (f"a derived cascaded PID {at}: inner velocity PI at {m:g} x {w_i / TWO_PI:.3g} Hz (K_Pi = {found.KPi:.4g}), "
                          f"outer PID fitted to the bandwidth with at most PD's peak ({pd_peak:.3g} dB), within Vallery's limits")


def _derived_fit(problem: Problem, kpi: float, pd_peak: float) -> CPIDGains | None:
    """The derived rule's outer PID for inner gain ``kpi`` (N m s/rad) on the ideal model at its target, from the
    ideal-inner-loop approximation (see :func:`cpid_rules`); None when no fit reaches the target."""
    plant, w_bw = problem.plant, TWO_PI * problem.target.bandwidth_hz
    # w_c = w_BW in the 2nd-order approximation; below w_n, the 1st-order one (k K_Po = w_BW)
    kpo = (w_bw**2 / plant.omega_n**2 - 1.0) / kpi if w_bw > 1.05 * plant.omega_n else w_bw / plant.stiffness
    return _outer_fit(problem, kpi, pd_peak, (math.log(kpo), math.log(1.0 / plant.stiffness)), exact_peak=False)


def _backed_off_rules(problem: Problem, kpi0: float) -> Iterator[tuple[CPIDGains, str]]:
    """The derived cascaded PID with its inner loop slowed: ``K_Pi = kpi0 / BACKOFF_STEP^j`` for ``j = 1 ..``
    :data:`BACKOFF_STEPS` (down to ``kpi0 / 4``, not below ``1.5 j_m``), the outer PID fitted as
    :func:`cpid_rules` fits it, each design that reaches the target with its words.

    What a fast inner velocity loop loses with one more sample of delay and less inertia (the inner loop's gain
    ``K_Pi / j_m`` rises by 1 / (1 - 10 %)) is its phase: slowing it is the robust fix, and the target bandwidth
    stays the outer PID's to fit. ``problem`` is on the ideal model at the target, ``kpi0`` in N m s/rad.
    """
    plant = problem.plant
    pd_peak = resonance_peak_db(closed_loop("pd", problem).H)
    for j in range(1, BACKOFF_STEPS + 1):
        kpi = kpi0 / BACKOFF_STEP**j
        if kpi < 1.5 * plant.inertia:
            return
        found = _derived_fit(problem, kpi, pd_peak)
        if found is not None:
            yield found, (f"a derived cascaded PID at {problem.target.bandwidth_hz:g} Hz (the problem has no [cpid] gains) with "
                          f"its inner velocity PI slowed for robustness: K_Pi = {kpi:.4g} = 2^(-{j}/8) x {kpi0:.4g}, the slowest rule's, "
                          f"outer PID fitted to the bandwidth with at most PD's peak ({pd_peak:.3g} dB), within Vallery's limits")


def vallery_gains(problem: Problem) -> CPIDGains:
    """The first of :func:`cpid_rules` (Vallery-style where it exists, else derived).

    Raises
    ------
    UnattainableTargetError
        No rule reaches the target bandwidth.
    """
    for gains, _ in cpid_rules(problem):
        return gains
    raise PhysicalLimitError(_no_cpid_words(problem))


def _no_cpid_words(problem: Problem) -> str:
    """Why no cascaded PID rule reaches the target, with the figures."""
    p = problem.plant
    return (f"no cascaded PID within Vallery's limits (K_Ii = 0.5 K_Pi, K_Io = 0.5 K_Po, K_Pi > j_m = {p.inertia:g} kg m^2) "
            f"reaches target.bandwidth_hz = {problem.target.bandwidth_hz:g} on the ideal model (natural frequency "
            f"{p.omega_n / TWO_PI:.3g} Hz), Vallery-style or with an inner loop of 0.5 to 16 times the faster of the target and the natural frequency; give reference gains in [cpid]")


def _outer_fit(problem: Problem, kpi: float, pd_peak: float, x0: tuple[float, float], exact_peak: bool) -> CPIDGains | None:
    """``K_Po``, ``K_Do`` (log-space least squares from ``x0``) that put the ideal loop's bandwidth on the target
    and its peak on PD's (``exact_peak``) or at most PD's; None when they do not."""
    from scipy.optimize import least_squares  # loaded when first needed

    w_bw = TWO_PI * problem.target.bandwidth_hz
    cpid = get_controller("cpid")

    kdo_floor = math.log(1e-6 / problem.plant.stiffness)  # k K_Do = 1e-6: no derivative action, but a gain the tuner can move

    def gains(x: np.ndarray) -> CPIDGains:
        kpo, kdo = math.exp(x[0]), math.exp(max(x[1], kdo_floor))
        return CPIDGains(KPo=kpo, KIo=0.5 * kpo, KDo=kdo, KPi=kpi, KIi=0.5 * kpi)

    def resid(x: np.ndarray) -> list[float]:
        try:
            cl = closed_loop(cpid, problem, gains(x))
        except (OverflowError, ParameterError):  # a search step beyond the float range: a poor point, not an error
            return [10.0, 10.0]
        if not np.all(cl.H.poles().real < 0):
            return [10.0, 10.0]
        bw = bandwidth(cl.H)
        miss = resonance_peak_db(cl.H) - pd_peak
        return [math.log(bw / w_bw) if math.isfinite(bw) else 10.0, (miss if exact_peak else max(0.0, miss)) / 3.0]

    sol = least_squares(resid, np.array(x0), method="lm", xtol=1e-12, ftol=1e-12, max_nfev=400)
    return gains(sol.x) if np.max(np.abs(sol.fun)) <= 1e-3 else None


def loop_bandwidth_hz(controller: Controller, problem: Problem, gains: Gains) -> float:
    """-3 dB bandwidth (Hz) of the loop on the problem's model (ideal or sampled); nan if unstable."""
    return closed_loop(controller, problem, gains).bandwidth_hz()


def _retarget(make: Callable[[float], Gains], controller: Controller, problem: Problem, target_hz: float,
              lo: float, hi: float) -> tuple[Gains, float] | None:
    """The setting x in [lo, hi] (log-scanned, then Brent) at which ``make(x)`` has the target bandwidth on the model."""
    def f(x: float) -> float:
        try:
            bw = loop_bandwidth_hz(controller, problem, make(x))
        except (UnattainableTargetError, ParameterError):
            return -math.inf  # the rule cannot make that setting: treat it as too slow
        return math.log(bw / target_hz) if math.isfinite(bw) and bw > 0 else math.nan

    xs = np.geomspace(lo, hi, 17)
    vals = [f(x) for x in xs]
    for x0, x1, v0, v1 in zip(xs, xs[1:], vals, vals[1:]):
        if math.isfinite(v0) and math.isfinite(v1) and v0 < 0 <= v1:
            x = brentq(f, x0, x1, xtol=1e-10 * x1, rtol=1e-10)
            return make(x), x
    return None


#: a reference whose |H| sags this far below 0 dB under half its bandwidth is no design at that target: its
#: first -3 dB crossing lies far below it (dB; the leaky integrators lower |H| at low frequency)
SAG_DB = 3.0


def _inner_scaled(g: CPIDGains, x: float) -> CPIDGains:
    """The cascaded PID with its inner PI (K_Pi, K_Ii) scaled by ``x``, as the paper's Table 3 retargets it."""
    return replace(g, KPi=g.KPi * x, KIi=g.KIi * x)


def _sag_db(controller: Controller, problem: Problem, gains: Gains, target_hz: float) -> float:
    """How far ``|H|`` falls below 0 dB between 1e-3 F and F / 2 (dB, >= 0)."""
    H = closed_loop(controller, problem, gains).H
    w = TWO_PI * np.geomspace(1e-3 * target_hz, 0.5 * target_hz, 400)
    return float(max(0.0, -20 * np.log10(np.min(H.mag(w)))))


#: reference designs already computed, by the repr of their arguments (every argument is a frozen value)
_MEMO: dict[str, tuple[Gains, str]] = {}
_MEMO_SIZE = 64


def reference_design(controller: Controller, problem: Problem, bandwidth_hz: float | None = None,
                     scenarios: Sequence[Problem] = ()) -> tuple[Gains, str]:
    """The design a tuned controller must be no worse than, and where it comes from.

    Remembered for the last few arguments: a sweep tunes many points against
    one reference, and on the implementation model an add-on's reference
    alpha costs a proof per scenario.

    At the problem's own target on the ideal model this is the paper's
    analytic tuning (the problem's ``[cpid]`` gains for the cascaded PID, or
    without them the design of :func:`_cpid_reference`). For another target ``F``, or on the
    implementation model, it is the same design *retargeted* so that the
    loop on the problem's model has bandwidth ``F``: the analytic rule with its
    bandwidth setting moved (as the paper retuned FSFt, FSFm and MRAC on its
    hardware), or the cascaded PID's inner PI scaled (as the paper's Table 3
    scales K_Pi, K_Ii with the target). Where no setting reaches ``F`` the
    design at the problem's target is kept, and the words say so. An add-on
    gets the retargeted inner design and the marginally passive alpha on the
    problem's model.

    Parameters
    ----------
    controller : Controller
    problem : Problem
    bandwidth_hz : float, optional
        The tuning target ``F``; default the problem's own.
    scenarios : sequence of Problem
        Variations (more delay, plant errors) that an add-on's alpha must also
        be passive in: on the implementation model the reference alpha is the
        largest one passive in every scenario.
    """
    key = repr((controller.name, problem, bandwidth_hz, tuple(scenarios)))
    if key not in _MEMO:
        if len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        gains, words = _reference_design(controller, problem, bandwidth_hz, scenarios)
        # an add-on's words are its inner design's, which carry the note already
        _MEMO[key] = gains, words + ("" if isinstance(controller, Addon) else softening_note(gains, problem))
    return _MEMO[key]


def softening_note(gains: Gains, problem: Problem) -> str:
    """Words for a torque-feedback design with ``K_P < 0`` (empty otherwise): what the negative gain means.

    The FSF and PD rules give ``K_P = w_d^2 / w_n^2 - 1``, negative when the
    loop's frequency ``w_d`` lies below the plant's natural frequency ``w_n``:
    the loop then *softens* the spring (the closed loop's stiffness is
    ``k (1 + K_P) < k``) instead of stiffening it. It is kept: it is the rule's
    answer at that target, stable and, with the rule's damping, passive; the
    tuner holds it fixed, since it tunes gains in log-space.
    """
    inner = gains
    while isinstance(inner, AddonGains):
        inner = inner.inner
    kp = getattr(inner, "KP", None)
    if not isinstance(inner, (TorqueFeedbackGains, FSFmGains)) or kp is None or kp >= 0:
        return ""
    p = problem.plant
    return (f"; K_P = {kp:.4g} < 0: the target lies near or below the natural frequency ({p.omega_n / TWO_PI:.3g} Hz), so the "
            f"torque loop softens the spring (closed-loop stiffness k (1 + K_P) = {p.stiffness * (1 + kp):.4g} of k = "
            f"{p.stiffness:g} N m/rad) instead of stiffening it")


def _reference_design(controller: Controller, problem: Problem, bandwidth_hz: float | None,
                      scenarios: Sequence[Problem]) -> tuple[Gains, str]:
    target = problem.target.bandwidth_hz if bandwidth_hz is None else float(bandwidth_hz)
    if isinstance(controller, Addon):
        inner, src = reference_design(controller.inner, problem, bandwidth_hz, scenarios)
        spec = addon_spec(controller, problem)
        try:
            alpha = addon_alpha(controller, problem, inner, spec, scenarios)
            if spec.alpha is None and any(q.controller_plant is not None for q in scenarios):
                # robust: marginal at a corner, float32 rounding would tip it over; back off a little
                alpha *= 1 - ROBUST_ALPHA_BACKOFF
            return AddonGains(inner=inner, alpha=alpha, filter_hz=spec.filter_hz), src
        except UnattainableTargetError:
            # the inner loop is not passive, so no passive alpha exists: start from alpha = 0
            alpha = 0.0 if spec.alpha is None else spec.alpha
            return (
                AddonGains(inner=inner, alpha=alpha, filter_hz=spec.filter_hz),
                f"{src}, with alpha = {alpha:g} (the inner {controller.inner.name} is not passive, so no passive alpha exists)",
            )
    base = base_controller(controller)
    if base.name == "cpid" and problem.cpid is None:
        return _cpid_reference(controller, problem, target, scenarios)
    src = "the problem's [cpid] reference gains" if base.name == "cpid" else _PLAIN
    plain = analytic_gains(controller, problem)
    if problem.implementation is None and target == problem.target.bandwidth_hz:
        return plain, src
    model = "ideal" if problem.implementation is None else "implemented"
    if base.name == "cpid":
        g0 = problem.cpid

        found = _retarget(lambda x: _inner_scaled(g0, x), controller, problem, target, 0.05, 20.0)
        sag = None if found is None else _sag_db(controller, problem, found[0], target)
        if found is not None and sag <= SAG_DB:
            return found[0], f"{src} with the inner PI (K_Pi, K_Ii) scaled by {found[1]:.4g}, so that the {model} loop's bandwidth is {target:g} Hz"
        # far below the problem's target, the scaled gains sag to -3 dB well below F: design afresh at F
        vallery_why = "no Vallery-style design reaches it either"
        try:
            gv = None if src.startswith("Vallery") else vallery_gains(problem.ideal().with_bandwidth(target))
        except UnattainableTargetError:
            gv = None
        if gv is not None:
            vallery_why = f"and so does a Vallery-style design at {target:g} Hz"
            fv = _retarget(lambda x: _inner_scaled(gv, x), controller, problem, target, 0.05, 20.0)
            if fv is not None and _sag_db(controller, problem, fv[0], target) <= SAG_DB:
                why = "" if sag is None else f" (the [cpid] gains scaled to {target:g} Hz sag {sag:.2g} dB below 0 dB under it)"
                return fv[0], (f"Vallery-style gains at {target:g} Hz with the inner PI scaled by {fv[1]:.4g}, so that the {model} "
                               f"loop's bandwidth is {target:g} Hz{why}")
        if found is not None:
            return found[0], (f"{src} with the inner PI (K_Pi, K_Ii) scaled by {found[1]:.4g}, so that the {model} loop's bandwidth "
                              f"is {target:g} Hz; but its |H| falls {sag:.2g} dB below 0 dB under {target / 2:g} Hz, so it misses the bandwidth "
                              f"target itself, {vallery_why})")
    else:
        found = _retarget(lambda x: analytic_gains(controller, problem.with_bandwidth(x)), controller, problem, target,
                          target / 10.0, target * 3.0)
        if found is not None:
            return found[0], f"the paper's analytic tuning at {found[1]:.4g} Hz, so that the {model} loop's bandwidth is {target:g} Hz"
    return plain, f"{src} (no setting of it reaches {target:g} Hz on the {model} loop; kept at the problem's target)"


_PLAIN = "the paper's analytic tuning"


def _outer_scaled(g: CPIDGains, x: float) -> CPIDGains:
    """The cascaded PID with its outer PID (K_Po, K_Io, K_Do) scaled by ``x``: the loop gain, inner loop kept."""
    return replace(g, KPo=g.KPo * x, KIo=g.KIo * x, KDo=g.KDo * x)


def _cpid_reference(controller: Controller, problem: Problem, target: float,
                    scenarios: Sequence[Problem] = ()) -> tuple[Gains, str]:
    """The cascaded PID's reference with no ``[cpid]`` table: the first of :func:`cpid_rules` at ``target`` (Hz)
    that, on the implementation model, its inner PI or else its outer PID scaled puts on the target without a sag.

    On the ideal model the rule's design has the target already. On the
    implementation model each rule's design is retargeted (inner PI scaled as
    the paper's Table 3 does, else the outer PID's loop gain) until the sampled
    loop's bandwidth is ``target``. The first design that is stable and passive
    in the problem and every one of ``scenarios`` (float check on the certified
    band; where the scenarios vary the plant, also a spectral radius of at most
    ``1 -`` :data:`STABILITY_DELTA`) and does not sag more than :data:`SAG_DB`
    below 0 dB under ``target / 2`` is taken. Where no rule's design is, the
    slowest one's inner loop is slowed step by step (:func:`_backed_off_rules`)
    and its designs tried in turn. Failing all of that, one that sags, then one
    that fails a scenario, each with words that say so (the scenario, with its figures).
    """
    rules = cpid_rules(problem.ideal().with_bandwidth(target))
    first = next(rules, None)
    if first is None:
        raise PhysicalLimitError(_no_cpid_words(problem.with_bandwidth(target)))
    if problem.implementation is None:
        return first
    delta = STABILITY_DELTA if any(q.controller_plant is not None for q in scenarios) else 0.0
    fallback: list[tuple[int, Gains, str]] = []  # (how bad, gains, words): 1 sags, 2 fails a scenario
    kpis: list[float] = []
    for g, words in itertools.chain([first], rules):
        kpis.append(g.KPi)
        if (hit := _retargeted(controller, problem, target, scenarios, delta, g, words, fallback)) is not None:
            return hit
    for g, words in _backed_off_rules(problem.ideal().with_bandwidth(target), min(kpis)):
        if (hit := _retargeted(controller, problem, target, scenarios, delta, g, words, fallback)) is not None:
            return hit
    if fallback:
        bad, g, text = min(fallback, key=lambda t: t[0])
        if bad == 2:
            text += (f" (no rule's design, nor the derived one with K_Pi slowed from {min(kpis):.4g} to "
                     f"{max(min(kpis) / BACKOFF_STEP**BACKOFF_STEPS, 1.5 * problem.plant.inertia):.4g} N m s/rad, passes every scenario)")
        return g, text
    return first[0], f"{first[1]} (no scaling of it reaches {target:g} Hz on the implemented loop; kept)"


def _retargeted(controller: Controller, problem: Problem, target: float, scenarios: Sequence[Problem], delta: float,
                g: CPIDGains, words: str, fallback: list[tuple[int, Gains, str]]) -> tuple[Gains, str] | None:
    """Rule design ``g`` retargeted on the implemented loop (inner PI, else outer PID scaled): the first that
    passes every scenario without a sag, or None with the others appended to ``fallback`` (see :func:`_cpid_reference`)."""
    for scaled, part in ((_inner_scaled, "inner PI (K_Pi, K_Ii)"), (_outer_scaled, "outer PID (K_Po, K_Io, K_Do)")):
        found = _retarget(lambda x, scaled=scaled: scaled(g, x), controller, problem, target, 0.05, 20.0)
        # the first -3 dB crossing jumps where a sag dips under it: Brent then lands on the jump, not the target
        if found is None or not abs(loop_bandwidth_hz(controller, problem, found[0]) / target - 1) < 1e-4:
            continue
        text = f"{words}, with the {part} scaled by {found[1]:.4g}, so that the implemented loop's bandwidth is {target:g} Hz"
        sag = _sag_db(controller, problem, found[0], target)
        short = scenario_shortfall(controller, problem, [problem, *scenarios], found[0], delta)
        if short:
            fallback.append((2, found[0], f"{text}; but it {short}"))
        elif sag > SAG_DB:
            fallback.append((1, found[0], f"{text}; but its |H| falls {sag:.2g} dB below 0 dB under {target / 2:g} Hz, so it "
                                          "misses the bandwidth target itself"))
        else:
            return found[0], text
    return None


def worst_re_z(controller: Controller, problems: Sequence[Problem], gains: Gains) -> float:
    """The smallest Re Z (N m s/rad) on the certified band over ``problems`` (implementation model; a dense float
    grid, not a proof), or ``-inf`` if the loop is unstable in one of them."""
    lows = []
    for q in problems:
        cl = closed_loop(controller, q, gains)
        if not cl.stable:
            return -math.inf
        lows.append(cl.min_re_z(0.0, q.implementation.passivity_hz)[0])
    return min(lows, default=math.inf)


def scenario_words(problem: Problem, q: Problem) -> str:
    """A scenario of ``problem`` in words, as :mod:`sea_tune.tuning.scenarios` names it (``"nominal"``,
    ``"delay 2, inertia -10 %, damping -10 %, stiffness +10 %"``), from its delay and plant."""
    parts = [] if q.implementation.delay_samples == problem.implementation.delay_samples else [f"delay {q.implementation.delay_samples}"]
    if q.controller_plant is not None:
        parts += [f"{key} {100 * (getattr(q.plant, key) / getattr(problem.plant, key) - 1):+.3g} %" for key in ("inertia", "damping", "stiffness")]
    return ", ".join(parts) or "nominal"


def scenario_shortfall(controller: Controller, problem: Problem, problems: Sequence[Problem], gains: Gains, delta: float) -> str:
    """Empty if the loop is stable with spectral radius ``<= 1 - delta`` and ``Re Z >= 0`` on the certified band
    in every one of ``problems`` (scenarios of ``problem``; float figures, a choice among candidates that the
    tuner then proves or refutes), else what fails first, in words with the scenario and its figure."""
    for q in problems:
        cl = closed_loop(controller, q, gains)
        rho = cl.spectral_radius()
        if not cl.stable:
            return f"is unstable in the scenario {scenario_words(problem, q)} (spectral radius {rho:.6g})"
        if rho > 1 - delta:
            return f"decays too slowly in the scenario {scenario_words(problem, q)} (spectral radius {rho:.6g} > 1 - {delta:g})"
        low, at = cl.min_re_z(0.0, q.implementation.passivity_hz)
        if low < -1e-12:
            return f"is not passive in the scenario {scenario_words(problem, q)} (Re Z = {low:.3g} N m s/rad at {at:.3g} Hz)"
    return ""
