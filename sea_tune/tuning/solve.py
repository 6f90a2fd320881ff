"""The optimisation-based tuner: ``sea_tune.solve`` and ``sea-tune solve``.

:func:`solve` resolves a :class:`~sea_tune.tuning.spec.TuneSpec` against the
problem (:mod:`~sea_tune.tuning.formulation`), picks a backend or a chain of
them from the registry (:mod:`~sea_tune.tuning.backends`) and runs each
through the one cutting-plane loop (:mod:`~sea_tune.tuning.loop`), which
decides every constraint exactly. Only an exactly verified answer has status
``"optimal"``; anything else is a result with another status, never an
exception and never a silent success.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as _v
from .._io import json_safe
from ..analysis.metrics import total_noise_rms
from ..analysis.summary import LoopSummary, summarize
from ..design.rules import closed_loop
from ..errors import ParameterError
from ..model.controllers import Controller, get_controller
from ..model.problem import Problem, load_problem
from ..status import Status
from .backends import choose
from .backends.base import Infeasibility
from .backends.ipopt import NLPCache
from .check import Check, verify_integral
from .constraints import BANDWIDTH_KINDS, Constraint, ConstraintKind
from .formulation import Resolved, RunOptions, gains_at, objective_parts, objective_value, resolve
from .loop import LoopResult, binding, run
from .result import TuneResult
from .robust import CHECK_WORDS, box_record, impedance_excess, reference_scenario_note, run_scenarios
from .spec import TuneSpec, spec_from_problem
from .starts import start_points, values_from_log
from .tolerances import TOLERANCES
from .verify import check_all, verification


def solve(
    problem: Problem | str | Path | None = None,
    controller: str | Controller = "cpid",
    spec: TuneSpec | None = None,
    *,
    bandwidth_hz: float | None = None,
    warm_start: TuneResult | Mapping[str, float] | None = None,
    warm_cuts: Mapping[str, Sequence[float]] | None = None,
    start_part: tuple[int, int] | None = None,
    nlp_cache: NLPCache | None = None,
) -> TuneResult:
    """Tune a controller's gains by optimisation and certify the answer exactly.

    Parameters
    ----------
    problem : Problem, path or None
        None gives the built-in default problem.
    controller : str or Controller
        A registry name such as ``"cpid"`` or ``"pd-dob"``.
    spec : TuneSpec, optional
        Default: the problem's ``[tune]`` table (all defaults if absent).
    bandwidth_hz : float, optional
        Overrides the spec's bandwidth target (an equality), Hz.
    warm_start : TuneResult or dict, optional
        Gains to start from (first of the multi-start points), e.g. the
        previous point of a sweep. With ``spec.multistart = 1`` it is the
        only start (a continuation); otherwise the fixed and seeded starts
        follow it.
    warm_cuts : dict, optional
        ``{constraint: frequencies in Hz}`` to add to the initial grids: the
        cutting planes a neighbouring solve needed (its ``solver["cuts_hz"]``),
        so that a continuation does not find them again. A TuneResult given
        as ``warm_start`` brings its own.
    start_part : (int, int), optional
        ``(k, m)``: the NLP solves from every m-th of its start points only,
        from the k-th (a front splits its most expensive solves over workers
        so). Each start's optimum is refined on its own grid, so the better
        certified of the m parts is normally the whole multi-start's answer;
        they differ only where a refinement retries cold from its own part's starts.
    nlp_cache : NLPCache, optional
        The NLPs this solve reuses and keeps (a sweep's points share one).
        Default: this thread's (:data:`~sea_tune.tuning.backends.ipopt.THREAD_CACHES`).

    Returns
    -------
    TuneResult
        Never raises for a solver failure; user errors in the inputs raise
        :class:`~sea_tune.errors.SeaTuneError`.
    """
    t0 = time.perf_counter()
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    sp = spec if spec is not None else spec_from_problem(prob)
    if bandwidth_hz is not None:
        sp = replace(sp, bandwidth_hz=bandwidth_hz)
    r = resolve(prob, ctrl, sp)
    opts = _run_options(r, warm_start, warm_cuts, start_part)
    out, info = _run(r, opts, nlp_cache)
    return _finish(r, out, info, t0)


def _run(r: Resolved, opts: RunOptions, nlp_cache: NLPCache | None) -> tuple[LoopResult, dict[str, Any]]:
    """The solve's chain (:func:`_run_chain`); robust, its scenarios posed in rounds, the worst violated first."""
    if r.robustness > 0:
        return run_scenarios(r, opts, lambda rp, o: _run_chain(rp, o, nlp_cache), check_all)
    return _run_chain(r, opts, nlp_cache)


def _run_options(r: Resolved, warm_start: TuneResult | Mapping[str, float] | None, warm_cuts: Mapping[str, Sequence[float]] | None,
                 start_part: tuple[int, int] | None) -> RunOptions:
    """The solve's run options from :func:`solve`'s arguments, each checked (see there)."""
    start = None
    if warm_start is not None:
        start = _warm_start(r, warm_start)
        if warm_cuts is None and isinstance(warm_start, TuneResult):
            warm_cuts = (warm_start.solver or {}).get("cuts_hz")
    if start_part is not None:
        ok = isinstance(start_part, tuple) and len(start_part) == 2 and all(isinstance(x, int) and not isinstance(x, bool) for x in start_part)
        if not ok or not 0 <= start_part[0] < start_part[1]:
            raise ParameterError(f"start_part must be (k, m) with whole numbers 0 <= k < m, got {start_part!r}")
        n = len(start_points(r, r.spec.multistart, RunOptions(start=start)))
        if start_part[0] >= n:
            raise ParameterError(f"start_part {start_part!r} leaves none of the {n} start points; use fewer parts or more tune.multistart")
    cuts: dict[str, np.ndarray] = {}
    if warm_cuts is not None:
        if not isinstance(warm_cuts, Mapping):
            raise ParameterError(f"warm_cuts must be a dict {{constraint: [Hz, ...]}}, got {type(warm_cuts).__name__}")
        banded = {c.name for c in r.constraints if c.timed or (not c.point and not c.integral)}  # a step target's cuts: times (s)
        unknown = sorted(set(map(str, warm_cuts)) - banded)
        if unknown:
            raise ParameterError(f"warm_cuts: unknown constraint(s) {unknown}; the banded constraints are {sorted(banded)}")
        for k, fs in warm_cuts.items():
            if isinstance(fs, (str, bytes)) or not isinstance(fs, (Sequence, np.ndarray)):
                raise ParameterError(f"warm_cuts.{k} must be a list of frequencies in Hz, got {fs!r}")
        cuts = {str(k): np.array([_v.positive(f"warm_cuts.{k}", f) for f in fs], float) for k, fs in warm_cuts.items()}
    return RunOptions(start=start, start_part=start_part, warm_cuts=cuts)


def _run_chain(r: Resolved, opts: RunOptions, nlp_cache: NLPCache | None) -> tuple[LoopResult, dict[str, Any]]:
    """The chosen backend through the loop (or the relaxation without the RMS bound), a diagnosis of its
    infeasibility, then each polisher, keeping the better certified answer."""
    chain = choose(r)
    relaxed = _relaxation_first(r, opts) if r.spec.method == "auto" else None
    if relaxed is not None:
        first, chain = relaxed
    else:
        first = run(chain[0], r, opts=opts, cache=nlp_cache, diagnose=True)
    out, info = first, first.info
    d = first.diagnosis if first.solver_failed else None
    if d is not None and d.found and d.feasible and first.status != Status.INFEASIBLE:
        # feasible first: the elastic problem found a point meeting every target on the grid; optimise from it
        point = _warm_start(r, values_from_log(r, np.array(d.log_values)))  # clipped into the bounds
        again = run(chain[0], r, opts=replace(opts, start=point), cache=nlp_cache)
        info = {**again.info, "feasible_first": f"after {first.status} from every start, restarted from a feasible point"}
        out = replace(again, info=info)
        if out.status != Status.OPTIMAL:
            out = replace(out, message=out.message + " Minimising the total violation found a point that meets every"
                          " target on the grid, and the solver failed from it too: the targets are not in conflict.")
    elif d is not None and (first.status == Status.INFEASIBLE or (d.found and not d.feasible)):
        status, message = _diagnosis_words(r, d)
        out = replace(out, status=status, message=message)
    for backend in chain[1:]:  # polishers: improve a certified answer, keep the better one
        if out.values is None:
            break
        polished = run(backend, r, out.values, opts=opts, cache=nlp_cache)
        info = {**info, "method": info["method"] + ", then " + polished.info["method"], "polish": polished.info}
        if polished.values is not None and objective_value(r, gains_at(r, polished.values)) < objective_value(r, gains_at(r, out.values)):
            out = replace(out, values=polished.values, checks=polished.checks)
    return out, info


def _relaxation_first(r: Resolved, opts: RunOptions) -> tuple[LoopResult, list[Any]] | None:
    """A bound only the NLP can pose (``noise_rms_max``), where a convex backend solves the rest: the convex
    answer without it, if it already meets it.

    That answer is optimal for the relaxed problem and feasible for the
    bounded one, so it is optimal for the bounded one too; and it is exact
    where the NLP backs off by its grid margin (an add-on's alpha at the
    passivity limit, the loud end of a noise front). None when the relaxation
    does not apply, fails, or misses the bound (then the NLP solves it all).
    """
    integral = [c for c in r.constraints if c.integral]
    if not integral:
        return None
    # what resolve() gives without the bound: the same problem less its integral constraints
    r0 = replace(r, spec=replace(r.spec, noise_rms_max=None), constraints=[c for c in r.constraints if not c.integral],
                 rms_hz=None, rms_w=None)
    chain0 = choose(r0)
    if chain0[0].method == "nlp":
        return None
    out0 = run(chain0[0], r0, opts=opts)
    if out0.status != Status.OPTIMAL or out0.values is None or out0.checks is None:
        return None
    extra = [verify_integral(c, r, gains_at(r, out0.values)) for c in integral]
    # with the NLP's margin, so that the numerical integral's own error cannot let a design a hair over through
    if not all(c.ok and c.slack >= TOLERANCES.quadrature for c in extra):
        return None
    info = {**out0.info, "relaxation": "solved without tune.noise_rms_max, which its answer meets"}
    return replace(out0, checks=list(out0.checks) + extra, info=info), chain0


def _warm_start(r: Resolved, warm_start: TuneResult | Mapping[str, float]) -> dict[str, float]:
    """Every free gain's start: the warm start's value clipped into its bounds where it gives one, else the reference's."""
    if isinstance(warm_start, TuneResult):
        if warm_start.gains is None:
            raise ParameterError(f"warm_start: the result ({warm_start.status}) has no gains to start from")
        ws = warm_start.gains.as_dict()
    elif isinstance(warm_start, Mapping):
        ws = dict(warm_start)
    else:
        raise ParameterError(f"warm_start must be a TuneResult or a dict of gains, got {type(warm_start).__name__}")
    start = dict(r.start)
    for n in r.free:
        if n in ws:
            x = _v.positive(f"warm_start.{n}", ws[n], "gains are optimised in log-space")
            lo, hi = r.bounds[n]
            start[n] = min(max(x, lo), hi)
    return start


def _diagnosis_words(r: Resolved, d: Infeasibility) -> tuple[Status, str]:
    """The status and message of a solver-declared infeasibility from its elastic problem's slacks."""
    if not d.found:
        return Status.SOLVER_ERROR, f"{d.solver} reported the problem infeasible, and the diagnosis failed too; try another tune.seed."
    if d.feasible:
        return Status.SOLVER_ERROR, f"{d.solver} reported infeasibility, but a feasible grid point exists; try another tune.seed or more tune.multistart."
    by_name = {c.name: c for c in r.constraints}
    groups: dict[str, float] = {}
    for c in r.constraints:
        key = "bandwidth" if c.kind in BANDWIDTH_KINDS else c.name
        groups[key] = max(groups.get(key, 0.0), d.slacks[c.name])
    worst = [k for k, s in sorted(groups.items(), key=lambda kv: -kv[1]) if s > 1e-5]
    # what the least-violating design actually achieves, in the units of each target, in each scenario
    try:
        g = gains_at(r, values_from_log(r, np.array(d.log_values)))
        reps = [(sc.name, summarize(closed_loop(r.controller, sc.problem, g), sc.problem)) for sc in r.scenarios]
    except Exception:  # noqa: BLE001 - the words below fall back to the normalised miss
        reps = []
    bandwidth = next((c for c in r.constraints if c.equality), None) or by_name[ConstraintKind.BANDWIDTH_LOW.value]
    parts = []
    for k in worst:
        c = by_name.get(k) or bandwidth
        where, rep = _failing_scenario(c, reps)
        parts.append(f"{c.words.split(' (')[0]} ({_achieved(c, rep, groups[k])}{where})")
    at_bounds = []
    for n, x in zip(r.free, d.log_values):
        lo, hi = r.bounds[n]
        if abs(x - math.log(hi)) < 1e-6:
            at_bounds.append(f"{n} at its upper bound {hi:g}")
        elif abs(x - math.log(lo)) < 1e-6:
            at_bounds.append(f"{n} at its lower bound {lo:g}")
    parts += _excess_partner(r, d, worst)
    msg = "infeasible: these targets conflict and cannot all be met: " + "; ".join(parts) + "."
    msg += _partners(r, d, worst)
    if at_bounds:
        msg += " At the least-violating point " + ", ".join(at_bounds) + " (widen tune.bounds if that is allowed)."
    excess = " or tune.impedance_excess_db" if any(c.uses_reference_z for c in r.constraints) else ""
    msg += (" Relax one of them: move tune.bandwidth_hz, or raise tune.noise_asd_max, tune.resonance_peak_db, "
            "tune.noise_rms_max or tune.tracking_error_max" + excess + (", tune.overshoot_pct, tune.settling_time_ms or tune.rise_time_ms"
                                                                       if any(c.timed for c in r.constraints) else "") + ", or free more gains.")
    if r.robustness > 0:
        msg += (f" The design must also hold at every corner of +-{100 * r.robustness:g} % inertia, damping and stiffness; "
                "a smaller tune.robustness (--robustness; 0 is the nominal design) relaxes that.")
    return Status.INFEASIBLE, msg


def _partners(r: Resolved, d: Infeasibility, worst: list[str]) -> str:
    """Where a step target alone is missed (they exist on the implementation model only): the targets at their
    bounds in the least-violating design (float screens), the other side of the conflict, in words."""
    if len(worst) != 1 or not any(c.timed and c.name == worst[0] for c in r.constraints):
        return ""
    try:
        from .verify_sampled import screen_binding

        names = [n for n in screen_binding(r, gains_at(r, values_from_log(r, np.array(d.log_values)))) if n not in worst]
    except Exception:  # noqa: BLE001 - the message stands without it
        return ""
    words = {c.name: c.words.split(" (")[0] for c in r.constraints}
    return (" It is missed so that these hold, at their bounds in the least-violating design: "
            + "; ".join(words[n] for n in names) + ".") if names else ""


def _excess_partner(r: Resolved, d: Infeasibility, worst: list[str]) -> list[str]:
    """The impedance excess, when the least-violating design meets it only at its bound (within 0.01 dB): then it is
    the other side of the conflict, though the elastic problem put all the violation on the targets it names."""
    con = next((c for c in r.constraints if c.uses_reference_z), None)
    if con is None or con.name in worst:
        return []
    ex = impedance_excess(r, gains_at(r, values_from_log(r, np.array(d.log_values))))
    bound = 10 * math.log10(con.c)
    if ex["max_db"] < bound - 0.01:
        return []
    return [f"{con.words} (at its bound in the closest design: {ex['max_db']:.3g} dB at {ex['at_hz']:.3g} Hz)"]


def _failing_scenario(c: Constraint, reps: list[tuple[str, LoopSummary]]) -> tuple[str, LoopSummary | None]:
    """The scenario to quote for ``c``: the one where a constraint posed in every scenario does worst (its
    lowest min Re Z), else the nominal one; with its name in words unless it is the nominal one."""
    if not reps:
        return "", None
    name, rep = min(reps, key=lambda nr: nr[1].min_re_z) if c.every_scenario else reps[0]
    return ("" if name == "nominal" else f", in scenario '{name}'"), rep


def _achieved(c: Constraint, rep: LoopSummary | None, slack: float) -> str:
    """How far the least-violating design is from one target (``c``, or the bandwidth's), in words."""
    if rep is not None:
        if c.kind in BANDWIDTH_KINDS and math.isfinite(rep.bandwidth_hz):
            return f"the closest design reaches {rep.bandwidth_hz:.4g} Hz"
        if c.kind is ConstraintKind.RESONANCE_PEAK:
            return f"the closest design peaks at {rep.resonance_peak_db:.4g} dB"
        if c.kind is ConstraintKind.NOISE and c.sensor in rep.noise_asd_peak:
            return f"the closest design has {rep.noise_asd_peak[c.sensor]['asd']:.4g} N m"
        if c.kind is ConstraintKind.NOISE_RMS:
            return f"the closest design has {total_noise_rms(rep.noise_rms):.4g} N m RMS"
        if c.kind is ConstraintKind.IMPEDANCE_EXCESS:  # the slack is on |Z / Z_ref|^2 over its bound
            return f"the closest design's |Z| exceeds it by {10 * math.log10(1 + max(slack, 0.0)):.3g} dB"
        if c.kind is ConstraintKind.PASSIVITY:
            return f"the closest design has min Re Z = {rep.min_re_z:.3g} N m s/rad at {rep.min_re_z_hz:.3g} Hz"
        st = rep.step or {}
        if c.kind is ConstraintKind.STEP_OVERSHOOT and st.get("overshoot_pct") is not None:
            return f"the closest design overshoots {st['overshoot_pct']:.4g} %"
        if c.kind is ConstraintKind.STEP_SETTLING and st.get("settling_time_ms") is not None:
            return f"the closest design settles in {st['settling_time_ms']:.4g} ms"
    return f"missed by {100 * slack:.3g} % of the bound"


def _finish(r: Resolved, out: LoopResult, info: dict[str, Any], t0: float) -> TuneResult:
    prob, ctrl = r.problem, r.controller
    ref_rep = summarize(closed_loop(ctrl, prob, r.reference_gains), prob, prove_bandwidth=True)
    ref_note = "" if ref_rep.passive else f" Note: the reference ({r.reference_source}) is NOT passive: {ref_rep.passivity}."
    if ref_rep.passive and r.robustness > 0:
        ref_note = reference_scenario_note(r)
    spec_d = r.spec.to_dict()
    words = {c.name: c.words for c in r.constraints}
    values = out.values if out.values is not None else out.uncertified
    ver = verification(r)
    gains = rep = cert = None
    scen: list[dict[str, Any]] = []
    checks_d: list[dict[str, Any]] = []
    bind: list[str] = []
    if values is not None:
        gains = gains_at(r, values)
        # the loop's own proof when it certified these values (a polisher's values are checked afresh)
        checks = out.checks if out.checks is not None else ver.check_all(r, gains)[0]
        checks_d = [_check_dict(c, words) for c in checks]
        cert, rep = ver.certify(r, gains)
        scen = ver.scenarios(r, gains, checks if out.values is not None else None)
    if out.values is not None:
        bind = binding(r, checks, out.values, info.get("constant", []))
        status = Status.OPTIMAL if cert.passive or not r.spec.passive else Status.NOT_CERTIFIED
        verified, passive = ver.words(r, cert)
        if any(c.integral for c in r.constraints):  # a numerical integral, not a proof: say so
            verified = verified.replace("every constraint", "every constraint but the noise RMS", 1)
            verified += ("; the total noise RMS within its bound by adaptive numerical integration "
                         "(about 1e-9 relative; the NLP posed it with a 1e-6 margin)")
        msg = (
            f"{ctrl.name} tuned and certified: {verified}; {passive}; {_stability_words(scen)}; "
            f"binding: {', '.join(bind) or 'none'}. Reference: {r.reference_source}.{ref_note}"
        )
    else:  # failures: a status and the reason, never an exception
        status, msg = out.status, f"{out.message} Reference: {r.reference_source}.{ref_note}"
    impl = None if prob.implementation is None else prob.implementation.to_dict()
    parts = None if gains is None else objective_parts(r, gains)
    box = None if gains is None else box_record(r, gains)
    return TuneResult(status, ctrl.name, gains, rep, None if parts is None else sum(parts.values()), bind, checks_d, cert,
                      ref_rep, r.reference_source, _clean(info), time.perf_counter() - t0, msg, spec_d, impl, parts, scen,
                      _clean(box) if box is not None else None, None if gains is None else impedance_excess(r, gains))


def _stability_words(scen: list[dict[str, Any]]) -> str:
    """The stability margin of the closest scenario, in words: the largest spectral radius, or the slowest pole."""
    if scen and scen[0]["spectral_radius"] is not None:
        worst = max(scen, key=lambda s: s["spectral_radius"])
        return (f"stability margin 1 - |z|max = {1 - worst['spectral_radius']:.3g} "
                f"(spectral radius {worst['spectral_radius']:.6g}, {worst['name']})")
    return f"slowest pole at {scen[0]['max_pole_real_rad_s']:.4g} rad/s" if scen else "stability not evaluated"


def _check_dict(c: Check, words: Mapping[str, str]) -> dict[str, Any]:
    d = {"name": c.name, "requirement": words.get(c.name, CHECK_WORDS.get(c.name, c.name)), "ok": c.ok, "slack": c.slack}
    if c.proof is not None:  # a step target's proof: its figures (StepProof.to_dict)
        d["step_proof"] = dict(c.proof)
    return d


def _clean(info: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(json_safe(info), default=str))
