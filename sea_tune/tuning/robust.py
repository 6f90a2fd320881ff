"""Robust by default: the requirements beyond the nominal loop, and the scenario cuts that pose them cheaply.

With ``tune.robustness > 0`` (the implementation model's default, see
:mod:`sea_tune.tuning.scenarios`) a certified design must also be:

- stable and passive with a margin (``Re Z >= `` :attr:`Resolved.passivity_floor
  <sea_tune.tuning.formulation.Resolved.passivity_floor>` on the certified band)
  in every scenario: the nominal plant and every corner of the error box, at
  the problem's delay and one more sample;
- decaying: every scenario's spectral radius at most ``1 -`` :data:`STABILITY_DELTA`;
- the same with its gains rounded to float32, as the firmware runs them
  (stable and passive in every scenario, proved again).

The corners are necessary, not sufficient: the result's robustness record also
samples the inside of the box (seeded) and reports the worst plant found.

Posing all eighteen scenarios in the NLP from the start costs nine times a
nominal solve. Most of them never bind, so the tuner poses the nominal pair
first, and *cuts* on scenarios as it cuts on frequencies: the answer is checked
in every scenario, the worst violated ones join the NLP, and it is re-solved
from the last answer, until every scenario holds (:func:`run_scenarios`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from fractions import Fraction
from typing import Any

import numpy as np

from ..analysis.sampled import SampledLoop
from ..exact.discrete import schur_stable
from ..exact.rational import Q
from ..model.gains import Gains
from ..status import Status
from .check import Check
from .formulation import Resolved, RunOptions, gains_at
from .scenarios import BOX_KEYS, STABILITY_DELTA

#: the robust checks' requirements in words (the constraints' own words are theirs)
CHECK_WORDS = {
    "stability_margin": f"every scenario's spectral radius <= 1 - {STABILITY_DELTA:g} (proved)",
    "float32_gains": "the gains rounded to float32 stable and passive (proved) in every scenario",
}
#: scenarios added to the NLP per round, the worst violated first, and rounds before the answer is what holds
SCENARIOS_PER_ROUND = 2
MAX_SCENARIO_ROUNDS = 8


def float32_gains(r: Resolved, gains: Gains) -> Gains:
    """``gains`` with every value rounded to the nearest float32, as a float32 firmware holds them."""
    return r.controller.gains_from_dict({k: float(np.float32(x)) for k, x in gains.as_dict().items()})


def decays(loop: SampledLoop, delta: float) -> bool:
    """Exactly: every root of the loop's characteristic polynomial has ``|z| <= 1 - delta`` (strictly below).

    The polynomial of ``z' = z / (1 - delta)`` is Schur stable exactly when
    every root of the original lies inside the circle of radius ``1 - delta``.
    """
    rho = 1 - Q(Fraction(delta))
    char = loop.characteristic()
    return schur_stable([c * rho**i for i, c in enumerate(char)])


def stability_margin_check(r: Resolved, loops: list[SampledLoop]) -> Check:
    """``stability_margin``: spectral radius <= 1 - delta in every scenario, decided exactly; the slack (in units
    of delta) from floating-point roots, a figure only."""
    delta = r.stability_delta
    ok = all(decays(lp, delta) for lp in loops)
    worst = max((float(np.max(np.abs(np.exp(lp.poles() * lp.period_s)), initial=0.0)) for lp in loops), default=0.0)
    return Check("stability_margin", bool(ok), (1 - delta - worst) / delta, ())


def float32_check(r: Resolved, gains: Gains) -> Check:
    """``float32_gains``: the gains rounded to float32 are stable and proved passive (Re Z >= 0) in every scenario."""
    g32 = float32_gains(r, gains)
    worst = math.inf
    for sc in r.scenarios:
        lp = SampledLoop(r.controller, sc.problem, g32)
        if not lp.stable:
            return Check("float32_gains", False, -1.0, ())
        v = lp.passivity()
        if not v.passive:
            return Check("float32_gains", False, min(v.min_re_z, 0.0), ())
        worst = min(worst, v.min_re_z)
    return Check("float32_gains", True, worst, ())


def scenario_violation(r: Resolved, gains: Gains, k: int) -> float:
    """How badly scenario ``k`` fails the stability-type requirements at ``gains``: 0 when it holds (a float screen),
    else a positive figure (instability counts most, then the passivity floor's shortfall, then slow decay)."""
    sc = r.scenarios[k]
    lp = SampledLoop(r.controller, sc.problem, gains)
    if not lp.stable:
        return 1e6
    bad = 0.0
    if r.spec.passive:
        fp = sc.problem.implementation.passivity_hz
        m, _ = lp.min_re_z(0.0, fp)
        if m < r.passivity_floor:
            bad += (r.passivity_floor - m) / max(abs(r.passivity_floor), 1e-12) + 1.0
    if r.stability_delta > 0 and not decays(lp, r.stability_delta):
        bad += 0.5
    return bad


def reference_scenario_note(r: Resolved) -> str:
    """Words for a result whose reference design (the start, and the budgets' source) fails a scenario, else ''."""
    ref = gains_at(r, {n: r.start[n] for n in r.free})
    bad = [(scenario_violation(r, ref, k), k) for k in range(1, len(r.scenarios))]
    worst = max(bad, default=(0.0, 0))
    if worst[0] <= 0:
        return ""
    sc = r.scenarios[worst[1]]
    lp = SampledLoop(r.controller, sc.problem, ref)
    how = "is unstable" if not lp.stable else f"has min Re Z = {lp.min_re_z(0.0, sc.problem.implementation.passivity_hz)[0]:.3g} N m s/rad"
    n_bad = sum(v > 0 for v, _ in bad)
    return (f" Note: the reference ({r.reference_source}) does not itself meet the robust requirements in {n_bad} of "
            f"{len(r.scenarios)} scenarios (in '{sc.name}' it {how}).")


def run_scenarios(r: Resolved, opts: RunOptions, chain: Callable[[Resolved, RunOptions], tuple[Any, dict[str, Any]]],
                  check_all: Callable[[Resolved, Gains], tuple[list[Check], bool]]) -> tuple[Any, dict[str, Any]]:
    """Solve ``r`` posing its scenarios in rounds (see the module's text); ``chain`` solves one posed problem.

    The first round poses the nominal plant at both delays, with every start.
    Each later round adds the :data:`SCENARIOS_PER_ROUND` worst violated
    scenarios and continues from the last answer (one start, its cuts
    carried). An answer that holds in every scenario is checked once more in
    full, every constraint proved in every scenario; that is the result.
    """
    posed = [0, 1] if len(r.scenarios) > 2 else list(range(len(r.scenarios)))
    rounds: list[dict[str, Any]] = []
    run_opts, spec = opts, r.spec
    first: Mapping[str, Any] | None = None
    for _ in range(MAX_SCENARIO_ROUNDS):
        # the float32 gains are proved once, for the answer that holds in every scenario
        rp = replace(r, spec=spec, scenarios=[r.scenarios[k] for k in posed], float32=False)
        out, info = chain(rp, run_opts)
        if out.values is None and spec is not r.spec:  # the continuation failed: search again from every start
            out, info = chain(replace(rp, spec=r.spec), RunOptions(warm_cuts=run_opts.warm_cuts))
        first = info if first is None else first
        record = {"posed": [r.scenarios[k].name for k in posed], "status": str(out.status)}
        rounds.append(record)
        if out.values is None:
            return _with_rounds(out, info, rounds, r, posed, first)
        gains = gains_at(r, out.values)
        bad = sorted(((scenario_violation(r, gains, k), k) for k in range(len(r.scenarios)) if k not in posed), reverse=True)
        bad = [(v, k) for v, k in bad if v > 0]
        if not bad:
            checks, stable = check_all(r, gains)
            failed = [c.name for c in checks if not c.ok] + ([] if stable else ["stability"])
            record["full_check"] = failed or "every constraint proved in every scenario"
            if not failed:
                return _with_rounds(replace(out, checks=checks), info, rounds, r, posed, first)
            if len(posed) == len(r.scenarios):
                msg = (f"not certified: the answer on the posed scenarios fails {', '.join(failed)} when proved in all "
                       f"{len(r.scenarios)} scenarios.")
                return _with_rounds(replace(out, values=None, uncertified=out.values, checks=None, message=msg,
                                            status=Status.NOT_CERTIFIED), info, rounds, r, posed, first)
            # a proof failed where the float screen passed: pose every scenario left
            bad = [(1.0, k) for k in range(len(r.scenarios)) if k not in posed]
        record["added"] = [r.scenarios[k].name for _, k in bad[:SCENARIOS_PER_ROUND]]
        posed = posed + [k for _, k in bad[:SCENARIOS_PER_ROUND]]
        cuts = (info or {}).get("cuts_hz") or {}
        run_opts = RunOptions(start=dict(out.values), warm_cuts={n: np.asarray(f, float) for n, f in cuts.items()})
        spec = replace(r.spec, multistart=1)  # a continuation: the first round searched already
    msg = f"not certified: after {MAX_SCENARIO_ROUNDS} rounds of scenario cuts some scenario still fails."
    return _with_rounds(replace(out, values=None, uncertified=out.values, checks=None, message=msg, status=Status.NOT_CERTIFIED),
                        info, rounds, r, posed, first)


#: the multi-start's figures, which the first round (every start) reports and a continuation would overwrite
_SEARCH_KEYS = ("starts", "converged", "distinct_optima", "certified", "certified_objective_spread_db")


def _with_rounds(out: Any, info: Mapping[str, Any], rounds: list[dict[str, Any]], r: Resolved, posed: list[int],
                 first: Mapping[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    search = {k: first[k] for k in _SEARCH_KEYS if first is not None and k in first}
    info = {**info, **search, "scenario_rounds": rounds, "scenarios_posed": len(posed), "scenarios_checked": len(r.scenarios)}
    return replace(out, info=info), info


#: seeded plants inside the box that a robust result samples (float screen) besides its proved corners
BOX_SAMPLES = 16


def box_record(r: Resolved, gains: Gains) -> dict[str, Any] | None:
    """What a robust result says of its robustness: what is proved (the scenarios) and what is sampled (the box).

    The inside of the box is sampled at :data:`BOX_SAMPLES` seeded plants
    (``tune.seed``), alternately at the problem's delay and one more sample:
    exact stability and the smallest Re Z on a dense float grid of the
    certified band (a screen, not a proof). None when ``tune.robustness`` is 0.
    """
    if r.robustness <= 0:
        return None
    rng = np.random.default_rng(r.spec.seed)
    n = r.problem.implementation.delay_samples
    worst: dict[str, Any] | None = None
    stable_all = passive_all = True
    for i in range(BOX_SAMPLES):
        errs = {k: float(e) for k, e in zip(BOX_KEYS, rng.uniform(-r.robustness, r.robustness, len(BOX_KEYS)))}
        delay = n + (i % 2)
        base = r.problem if delay == n else replace(r.problem, implementation=r.problem.implementation.with_delay(delay))
        q = base.with_plant_errors(errs)
        lp = SampledLoop(r.controller, q, gains)
        m, at = lp.min_re_z(0.0, q.implementation.passivity_hz) if lp.stable else (-math.inf, math.nan)
        stable_all &= lp.stable
        passive_all &= m >= 0
        if worst is None or m < worst["min_re_z"]:
            worst = {"errors": errs, "delay_samples": delay, "stable": lp.stable, "min_re_z": m, "min_re_z_hz": at}
    return {
        "error": r.robustness,
        "proved": (f"stable, Re Z >= {r.passivity_floor:.3g} N m s/rad on the certified band and spectral radius <= "
                   f"1 - {r.stability_delta:g} in {len(r.scenarios)} scenarios (the nominal plant and every corner of "
                   f"+-{100 * r.robustness:g} % inertia, damping and stiffness, at delay {n} and {n + 1}); the gains "
                   "rounded to float32 stable and passive in every one"),
        "passivity_floor": r.passivity_floor,
        "stability_delta": r.stability_delta,
        "sampled": {"samples": BOX_SAMPLES, "seed": r.spec.seed, "stable": bool(stable_all), "passive": bool(passive_all),
                    "how": "exact stability; min Re Z on a dense float grid (a screen, not a proof)", "worst": worst},
    }


def impedance_excess(r: Resolved, gains: Gains) -> dict[str, Any]:
    """Where the tuned |Z| exceeds the reference's most over the impedance band (dB, Hz), on the problem's model.

    The mean of 20 log10 |Z| can improve while |Z| rises above the reference's
    over part of the band; this is the worst such rise (negative: below the
    reference everywhere), on the objective's nodes and a 400-point log grid.
    """
    from ..design.rules import closed_loop

    lo, hi = r.spec.impedance_band_hz or r.problem.analysis.impedance_band_hz
    f = np.unique(np.concatenate([r.objective_hz, np.geomspace(lo, hi, 400)]))
    w = 2 * np.pi * f
    tuned = closed_loop(r.controller, r.problem, gains).Z.mag(w)
    ref = closed_loop(r.controller, r.problem, r.reference_gains).Z.mag(w)
    excess = 20 * np.log10(tuned / ref)
    i = int(np.argmax(excess))
    out = {"max_db": float(excess[i]), "at_hz": float(f[i]), "band_hz": [float(lo), float(hi)],
           "how": "20 log10 (|Z| / |Z_reference|), the largest on a dense grid of the impedance band"}
    posed = next((c for c in r.constraints if c.uses_reference_z), None)
    if posed is not None:  # tune.impedance_excess_db: a constraint, proved on its band like every other
        out["bound_db"] = 10 * math.log10(posed.c)  # as posed: the robust default's 0 dB with the reference's 2e-6 slack
        out["within_bound"] = bool(excess[i] <= out["bound_db"])
    return out
