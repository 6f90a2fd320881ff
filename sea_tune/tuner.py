"""The optimisation-based tuner: ``sea_tune.solve`` and ``sea-tune solve``.

:func:`solve` poses gain selection as a constrained problem (targets of
:class:`~sea_tune.spec.TuneSpec`), solves it on a frequency grid with IPOPT
(:mod:`sea_tune.nlp`) or, for an add-on's alpha, as a convex program
(:mod:`sea_tune.convex`), and then decides every constraint exactly
(:mod:`sea_tune.constraints`). Where the grid answer violates a constraint
between grid points, those frequencies join the grid and the problem is
solved again (cutting planes). Only an exactly verified answer has status
``"optimal"``; anything else is a result with another status, never an
exception and never a silent success.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import ControllerReport, bandwidth, closed_loop, json_safe, peak_gain, report, resonance_peak_db
from .constraints import Check, Constraint, verify, x_polys
from .controllers import Addon, Controller, Gains, get_controller
from .errors import ParameterError
from .passivity import PassivityCertificate, certify_controller, is_hurwitz
from .problem import Problem, load_problem
from . import _validate as _v
from .spec import ALPHA_KEYS, TuneSpec, check_free, default_bounds, peak_from_damping, reference_design, spec_from_problem

#: The one status vocabulary of every tuning result.
STATUSES = ("optimal", "infeasible", "iteration_limit", "solver_error", "not_certified")
TWO_PI = 2.0 * math.pi
BINDING_TOL = 1e-4
#: "no worse than the reference" allows this relative slack (2 ppm), twice the NLP's
#: tightening, so that the reference design is itself strictly feasible on the grid
REF_RTOL = 2e-6
REF_TOL_DB = 20 * math.log10(1 + REF_RTOL)
SENSOR_WORDS = {"torque": "torque", "motor_velocity": "motor-velocity", "output_acceleration": "output-acceleration"}


@dataclass
class TuneResult:
    """Outcome of :func:`solve`.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES`; ``"optimal"`` only when every constraint of
        the spec (passivity included, unless the spec waives it) was verified
        exactly.
    controller : str
    gains : Gains or None
        The tuned gains (for a failure: the best point found, if any).
    report : ControllerReport or None
        Every metric ``sea-tune analyze`` reports, for ``gains``.
    objective : float or None
        Mean of 20 log10 |Z| over the impedance band (dB re 1 N m s/rad),
        plus the noise penalty if weighted.
    binding : list of str
        Constraints met with equality (within 1e-4 relative) and gains at a bound.
    checks : list of dict
        The exact check of every constraint: name, words, ok, slack.
    certificate : PassivityCertificate or None
    reference : ControllerReport or None
        The reference design the defaults compare against.
    reference_source : str
    solver : dict
        Method, starts, iterations, IPOPT/Clarabel statuses, grid cuts, times.
    solve_time_s : float
        Wall time of the whole solve, s.
    message : str
        One paragraph for people: what happened, and for a failure, why.
    spec : dict
    """

    status: str
    controller: str
    gains: Gains | None
    report: ControllerReport | None
    objective: float | None
    binding: list[str]
    checks: list[dict[str, Any]]
    certificate: PassivityCertificate | None
    reference: ControllerReport | None
    reference_source: str
    solver: dict[str, Any]
    solve_time_s: float
    message: str
    spec: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "optimal"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the ``analyze --json`` controller object plus the tuning fields."""
        base = self.report.to_dict() if self.report is not None else {"name": self.controller}
        if self.report is None and self.gains is not None:
            base["gains"] = self.gains.as_dict()
        base.update(
            status=self.status,
            objective=self.objective,
            solve_time_s=self.solve_time_s,
            binding=list(self.binding),
            checks=self.checks,
            certificate=None if self.certificate is None else _cert_dict(self.certificate),
            reference={"source": self.reference_source, "report": None if self.reference is None else self.reference.to_dict()},
            solver=self.solver,
            message=self.message,
            spec=self.spec,
        )
        return json_safe(base)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TuneResult:
        """Inverse of :meth:`to_dict`."""
        ctrl = get_controller(d["name"])
        gains = ctrl.gains_from_dict(d["gains"]) if d.get("gains") is not None else None
        rep = _report_from_dict(d) if "bandwidth_hz" in d else None
        ref = d.get("reference") or {}
        cert = d.get("certificate")
        return cls(
            status=d["status"],
            controller=d["name"],
            gains=gains,
            report=rep,
            objective=d.get("objective"),
            binding=list(d.get("binding", [])),
            checks=list(d.get("checks", [])),
            certificate=None if cert is None else PassivityCertificate(**{k: _inf(v) if k == "min_re_z_hz" else v for k, v in cert.items()}),
            reference=None if ref.get("report") is None else _report_from_dict(ref["report"]),
            reference_source=ref.get("source", ""),
            solver=dict(d.get("solver", {})),
            solve_time_s=float(d.get("solve_time_s", 0.0)),
            message=d.get("message", ""),
            spec=dict(d.get("spec", {})),
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def write(self, path: str | Path) -> None:
        """Write the JSON atomically: a temporary file in the same folder, then a rename."""
        write_atomic(path, self.to_json() + "\n")


def check_writable(path: str | Path, field: str = "path") -> None:
    """Raise a clear error unless ``path`` names a file that can be written in an existing folder."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ParameterError(f"{field}: {p} is a folder; give a file name such as {p / 'result.json'}")
    if not folder.is_dir():
        raise ParameterError(f"{field}: folder {folder} does not exist; create it or choose another path")
    if not os.access(folder, os.W_OK):
        raise ParameterError(f"{field}: folder {folder} is not writable; choose another path")


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    check_writable(path)
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _cert_dict(c: PassivityCertificate) -> dict[str, Any]:
    from dataclasses import asdict

    return asdict(c)


def _inf(x: Any) -> Any:
    return math.inf if x is None else x


def _report_from_dict(d: Mapping[str, Any]) -> ControllerReport:
    from dataclasses import fields

    names = {f.name for f in fields(ControllerReport)}
    kw = {k: d[k] for k in names if k in d}
    for k in ("min_re_z_hz", "bandwidth_hz", "resonance_peak_db", "dc_gain", "min_re_z"):
        if k in kw and kw[k] is None:
            kw[k] = math.inf if k in ("min_re_z_hz", "bandwidth_hz") else math.nan
    return ControllerReport(**kw)


# ------------------------------------------------------------------- the spec


@dataclass
class Resolved:
    """A spec with every default filled in from the problem and reference design."""

    controller: Controller
    problem: Problem
    spec: TuneSpec
    free: list[str]
    fixed: dict[str, float]
    start: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    constraints: list[Constraint]
    omega0: float
    reference_gains: Gains
    reference_source: str
    noise_ref: dict[str, tuple[float, float]]
    objective_hz: np.ndarray
    grid_hz: np.ndarray


def resolve(problem: Problem, controller: Controller, spec: TuneSpec) -> Resolved:
    """Fill every default of ``spec`` from ``problem`` and the reference design."""
    ref_gains, ref_src = reference_design(controller, problem)
    ref_cl = closed_loop(controller, problem, ref_gains)
    flat_ref = ref_gains.as_dict()
    if spec.free is not None:
        free = list(spec.free)
    else:  # by default, gains <= 0 in the reference (a PI instead of a PID) stay there: log-space needs > 0
        free = [n for n in controller.tunable if flat_ref[n] > 0 or n in ALPHA_KEYS]
        held = [n for n in controller.tunable if n not in free]
        if held:
            ref_src += f"; {', '.join(held)} held at {', '.join(f'{flat_ref[n]:g}' for n in held)} (not positive, so not tuned)"
        if not free:
            raise ParameterError(f"{controller.name}: no tunable gain is positive in the reference design; name tune.free explicitly")
    check_free(controller, free, flat_ref)
    unknown_b = sorted(set(spec.bounds) - set(free))
    if unknown_b:
        raise ParameterError(f"tune.bounds names {unknown_b}, which are not free; free gains are {free}")
    bounds = {n: spec.bounds.get(n, default_bounds(n, flat_ref[n])) for n in free}
    start = {n: min(max(flat_ref[n], bounds[n][0]), bounds[n][1]) for n in free}
    fixed = {k: x for k, x in flat_ref.items() if k not in free}

    bw = spec.bandwidth_hz if spec.bandwidth_hz is not None else problem.target.bandwidth_hz
    if spec.bandwidth_hz is None and isinstance(controller, Addon) and set(free) <= set(ALPHA_KEYS) | {"filter_hz", "inner_filter_hz"}:
        # only the add-on moves, and it leaves H alone: the target is the inner loop's own bandwidth
        bw = bandwidth(ref_cl.H) / TWO_PI
    cons: list[Constraint] = []
    if isinstance(bw, tuple):
        lo_bw, hi_bw = bw
        bw_words = f"bandwidth in [{lo_bw:g}, {hi_bw:g}] Hz"
        omega0 = TWO_PI * math.sqrt(lo_bw * hi_bw)
    else:
        lo_bw, hi_bw = bw * (1 - spec.bandwidth_rtol), bw * (1 + spec.bandwidth_rtol)
        bw_words = f"bandwidth {bw:g} Hz"
        omega0 = TWO_PI * bw
        cons.append(Constraint("bandwidth_eq", bw_words, "h2n", "h2d", 0.5, ">=", bw, bw))
    cons.append(Constraint("bandwidth_low", bw_words + " (|H| >= |H(0)|/sqrt 2 below it)", "h2n", "h2d", 0.5, ">=", 0.0, lo_bw))
    cons.append(Constraint("bandwidth_high", bw_words + " (|H| < |H(0)|/sqrt 2 above it)", "h2n", "h2d", 0.5, "<=", hi_bw, hi_bw))

    if spec.damping_ratio is not None:
        peak_db = peak_from_damping(spec.damping_ratio)
    elif spec.resonance_peak_db is not None:
        peak_db = spec.resonance_peak_db
    else:
        peak_db = resonance_peak_db(ref_cl.H) + REF_TOL_DB
    cons.append(Constraint("resonance_peak", f"resonance peak <= {peak_db:.4g} dB", "h2n", "h2d", 10 ** (peak_db / 10), "<=", 0.0, math.inf))

    noise_ref = {}
    budgets = dict(spec.noise_asd_max or {})
    for s in controller.sensors:
        sigma = problem.sensors.sigma(s)
        pk, _ = peak_gain(ref_cl.T[s])
        if s not in budgets and pk > 0:  # a sensor the reference does not feed back sets no budget
            budgets[s] = pk * sigma * (1 + REF_RTOL)
        if s in budgets:
            b = budgets[s]
            cons.append(Constraint(f"noise:{s}", f"{SENSOR_WORDS[s]}-noise ASD <= {b:.4g} N m", f"t2_{s}", "zd2", (b / sigma) ** 2, "<=", 0.0, math.inf))
        f_ref = np.logspace(math.log10(omega0 / TWO_PI) - 3, math.log10(omega0 / TWO_PI) + 2, 200)
        noise_ref[s] = (sigma, float(np.mean((ref_cl.T[s].mag(TWO_PI * f_ref) * sigma) ** 2)))
    extra = sorted(set(budgets) - set(controller.sensors))
    if extra:
        raise ParameterError(f"tune.noise_asd_max: {controller.name} does not use sensor(s) {extra}; it uses {list(controller.sensors)}")

    t = spec.tracking_error_max
    if t == "reference":
        rp = x_polys(controller.closed_loop(problem.plant, ref_gains, exact=True), controller.sensors)
        cons.append(
            Constraint(
                "tracking",
                f"tracking error |1 - H| no larger than the reference's up to {spec.tracking_band_hz:g} Hz",
                "e2n", "e2d", (1 + REF_RTOL) ** 2, "<=", 0.0, spec.tracking_band_hz,
                extra_a=tuple(rp["e2d"]), extra_b=tuple(rp["e2n"]),
            )
        )
    elif t is not None:
        cons.append(Constraint("tracking", f"tracking error |1 - H| <= {t:g} up to {spec.tracking_band_hz:g} Hz", "e2n", "e2d", float(t) ** 2, "<=", 0.0, spec.tracking_band_hz))
    if spec.passive:
        cons.append(Constraint("passivity", "passive apparent impedance (Re Z >= 0 at all frequencies)", "zr", "zd2", 0.0, ">=", 0.0, math.inf, passivity_like=True))
    if spec.passivity_margin > 0:
        lo, hi = spec.margin_band_hz
        cons.append(Constraint("passivity_margin", f"Re Z >= {spec.passivity_margin:g} N m s/rad over {lo:g}-{hi:g} Hz", "zr", "zd2", spec.passivity_margin, ">=", lo, hi, passivity_like=True))

    f0 = omega0 / TWO_PI
    grid = np.logspace(math.log10(f0) - 3, math.log10(f0) + 2, 5 * spec.grid_per_decade + 1)
    lo_z, hi_z = spec.impedance_band_hz
    obj = np.logspace(math.log10(lo_z), math.log10(hi_z), 41)
    return Resolved(controller, problem, spec, free, fixed, start, bounds, cons, omega0, ref_gains, ref_src, noise_ref, obj, grid)


def initial_grids(r: Resolved) -> dict[str, np.ndarray]:
    """Each banded constraint's grid: the common grid inside its band, plus the band's ends."""
    out = {}
    for c in r.constraints:
        if c.point:
            continue
        g = r.grid_hz[(r.grid_hz >= c.lo_hz) & (r.grid_hz <= c.hi_hz)]
        ends = [x for x in (c.lo_hz, c.hi_hz) if 0 < x < math.inf]
        out[c.name] = np.unique(np.concatenate([g, ends]))
    return out


# ------------------------------------------------------------------ checking


def check_all(r: Resolved, gains: Gains) -> tuple[list[Check], bool]:
    """Exact check of every constraint and of stability, for numeric gains."""
    cl = r.controller.closed_loop(r.problem.plant, gains, exact=True)
    stable = is_hurwitz(cl.h_den)
    xp = x_polys(cl, r.controller.sensors)
    checks = [verify(c, xp) for c in r.constraints if c.name != "bandwidth_eq"]
    return checks, stable


def refine_grids(grids: dict[str, np.ndarray], checks: list[Check]) -> list[Check]:
    """Add each failed check's violating frequencies to its grid (cutting planes).

    Returns the checks that added points; point constraints have no grid.
    """
    refined = [c for c in checks if not c.ok and c.violations and c.name in grids]
    for c in refined:
        grids[c.name] = np.unique(np.concatenate([grids[c.name], np.asarray(c.violations)]))
    return refined


def gains_at(r: Resolved, values: Mapping[str, float]) -> Gains:
    """Gains from free values (clipped into their bounds: IPOPT may step 1e-8 outside) and the fixed ones."""
    flat = dict(r.fixed)
    flat.update({k: min(max(float(x), r.bounds[k][0]), r.bounds[k][1]) for k, x in values.items()})
    return r.controller.gains_from_dict(flat)


def _binding(r: Resolved, checks: list[Check], values: Mapping[str, float], constant: list[str]) -> list[str]:
    """Constraints met with equality that depend on the free gains, and gains at a bound."""
    out = [c.name for c in checks if c.ok and c.slack <= BINDING_TOL and c.name not in constant]
    if any(c.name == "bandwidth_eq" for c in r.constraints) and "bandwidth_eq" not in constant:
        out = [n for n in out if n not in ("bandwidth_low", "bandwidth_high")]
        out.insert(0, "bandwidth")
    for n, x in values.items():
        lo, hi = r.bounds[n]
        if abs(math.log(x / lo)) <= 1e-6:
            out.append(f"bound:{n}>={lo:g}")
        elif abs(math.log(hi / x)) <= 1e-6:
            out.append(f"bound:{n}<={hi:g}")
    return out


def objective_value(r: Resolved, gains: Gains) -> float:
    """The objective at ``gains``, evaluated in floating point on the objective grid."""
    cl = closed_loop(r.controller, r.problem, gains)
    f = float(np.mean(20 * np.log10(cl.Z.mag(TWO_PI * r.objective_hz))))
    if r.spec.noise_weight > 0:
        grid = r.grid_hz
        for s, (sigma, ref) in r.noise_ref.items():
            f += r.spec.noise_weight * float(np.mean((cl.T[s].mag(TWO_PI * grid) * sigma) ** 2)) / ref
    return f


# --------------------------------------------------------------------- solve


def solve(
    problem: Problem | str | Path | None = None,
    controller: str | Controller = "cpid",
    spec: TuneSpec | None = None,
    *,
    bandwidth_hz: float | None = None,
    warm_start: TuneResult | Mapping[str, float] | None = None,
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
        previous point of a sweep.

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
    if warm_start is not None:
        if isinstance(warm_start, TuneResult):
            if warm_start.gains is None:
                raise ParameterError(f"warm_start: the result ({warm_start.status}) has no gains to start from")
            ws = warm_start.gains.as_dict()
        elif isinstance(warm_start, Mapping):
            ws = dict(warm_start)
        else:
            raise ParameterError(f"warm_start must be a TuneResult or a dict of gains, got {type(warm_start).__name__}")
        for n in r.free:
            if n in ws:
                x = _v.positive(f"warm_start.{n}", ws[n], "gains are optimised in log-space")
                lo, hi = r.bounds[n]
                r.start[n] = min(max(x, lo), hi)
    alpha_only = isinstance(ctrl, Addon) and r.free == ["alpha"]
    if sp.method == "convex" or (sp.method == "auto" and alpha_only):
        from .convex import solve_alpha, solve_cpid_outer

        if alpha_only:
            values, solver = solve_alpha(r)
        elif ctrl.name == "cpid":
            values, solver = _solve_nlp(r)
            if values is not None:  # polish the outer gains convexly, keep the better certified answer
                polished, pinfo = solve_cpid_outer(r, values)
                solver = {**solver, "method": solver["method"] + ", then " + pinfo["method"], "polish": pinfo}
                if polished is not None and objective_value(r, gains_at(r, polished)) < objective_value(r, gains_at(r, values)):
                    values = polished
        else:
            raise ParameterError(
                "tune.method = \"convex\" applies to an add-on's alpha alone (tune.free = [\"alpha\"]) "
                "and to the cascaded PID's outer gains; use method \"nlp\" or \"auto\" for "
                f"{ctrl.name} with free gains {r.free}"
            )
    else:
        values, solver = _solve_nlp(r)
    return _finish(r, values, solver, t0)


def start_points(r: Resolved, n: int) -> list[np.ndarray]:
    """Seeded multi-start points in log-gains: the start itself, then up to 3x either side, in the bounds."""
    rng = np.random.default_rng(r.spec.seed)
    x_start = np.array([math.log(r.start[k]) for k in r.free])
    lb = np.array([math.log(r.bounds[k][0]) for k in r.free])
    ub = np.array([math.log(r.bounds[k][1]) for k in r.free])
    return [x_start] + [
        np.clip(x_start + rng.uniform(-1.0, 1.0, size=x_start.size) * math.log(3.0), lb, ub) for _ in range(n - 1)
    ]


def _solve_nlp(r: Resolved) -> tuple[dict[str, float] | None, dict[str, Any]]:
    from .nlp import TunerNLP

    starts = start_points(r, r.spec.multistart)
    grids = initial_grids(r)
    info: dict[str, Any] = {"method": "nlp (CasADi + IPOPT)", "starts": len(starts), "rounds": [], "iterations": 0}
    best_x = None
    lam = None
    nlp = None
    for rnd in range(r.spec.max_cuts + 1):
        tb = time.perf_counter()
        if nlp is None:  # (re)build only when the grid's spare slots are used up
            nlp = TunerNLP(r.controller, r.problem.plant, r.fixed, r.free, r.bounds, r.constraints, grids,
                           r.objective_hz, r.omega0, r.noise_ref, r.spec.noise_weight)
        build = time.perf_counter() - tb
        xs = starts if best_x is None else [best_x]
        sols = [nlp.solve(x0, lam if best_x is not None else None) for x0 in xs]
        info["iterations"] += sum(s.iterations for s in sols)
        rinfo = {"grid_points": int(sum(g.size for g in grids.values())), "build_s": build,
                 "return_status": [s.return_status for s in sols]}
        info["rounds"].append(rinfo)
        info["constant"] = nlp.constant
        ok = sorted((s for s in sols if s.status == "optimal"), key=lambda s: s.f)
        if not ok:
            info["nlp"] = nlp
            info["failed"] = sols
            return None, info
        # the best grid optimum that verifies exactly wins; else refine the grid at the best one's violations
        best = ok[0]
        for s in ok:
            vals = _values(r, s.x)
            checks, stable = check_all(r, gains_at(r, vals))
            if stable and all(c.ok for c in checks):
                info["certified_round"] = rnd
                return vals, info
            if s is best:
                best_checks, best_stable = checks, stable
        best_x, lam = best.x, best.lam_g
        rinfo["violated"] = [c.name for c in best_checks if not c.ok] + ([] if best_stable else ["stability"])
        const_bad = [c for c in best_checks if not c.ok and c.name in nlp.constant]
        if const_bad:
            words = "; ".join(k.words for k in r.constraints if k.name in {c.name for c in const_bad})
            info.update(status="infeasible", message=f"infeasible: {words} does not depend on the free gains {r.free} and is not met; free more gains or relax it.")
            return None, info
        refined = refine_grids(grids, best_checks)
        for c in refined:
            if not nlp.add_points(c.name, c.violations):
                nlp, lam = None, None  # out of slots: rebuild on the grown grid
        if not refined:
            break
    info["uncertified"] = _values(r, best_x) if best_x is not None else None
    return None, info


def _values(r: Resolved, x: np.ndarray) -> dict[str, float]:
    """Free gains from log values, clipped into their bounds."""
    return {n: min(max(math.exp(xi), r.bounds[n][0]), r.bounds[n][1]) for n, xi in zip(r.free, x)}


def _finish(r: Resolved, values: dict[str, float] | None, info: dict[str, Any], t0: float) -> TuneResult:
    prob, ctrl = r.problem, r.controller
    ref_rep = report(closed_loop(ctrl, prob, r.reference_gains), prob)
    ref_note = "" if ref_rep.passive else f" Note: the reference ({r.reference_source}) is NOT passive: {ref_rep.passivity}."
    nlp = info.pop("nlp", None)
    failed = info.pop("failed", None)
    uncertified = info.pop("uncertified", None)
    spec_d = r.spec.to_dict()
    words = {c.name: c.words for c in r.constraints}
    if values is not None:
        gains = gains_at(r, values)
        checks, _ = check_all(r, gains)
        cert = certify_controller(ctrl, prob.plant, gains)
        rep = report(closed_loop(ctrl, prob, gains), prob, cert)
        binding = _binding(r, checks, values, info.get("constant", []))
        status = "optimal" if cert.passive or not r.spec.passive else "not_certified"
        msg = (
            f"{ctrl.name} tuned and certified: every constraint verified exactly; "
            f"{'passive (exact certificate)' if cert.passive else 'not passive (passivity not required)'}; "
            f"binding: {', '.join(binding) or 'none'}. Reference: {r.reference_source}.{ref_note}"
        )
        return TuneResult(status, ctrl.name, gains, rep, objective_value(r, gains), binding,
                          [_check_dict(c, words) for c in checks], cert, ref_rep, r.reference_source,
                          _clean(info), time.perf_counter() - t0, msg, spec_d)
    # failures: a status and the reason, never an exception
    gains = rep = cert = None
    checks_d: list[dict[str, Any]] = []
    if uncertified is not None:
        gains = gains_at(r, uncertified)
        checks, _ = check_all(r, gains)
        checks_d = [_check_dict(c, words) for c in checks]
        cert = certify_controller(ctrl, prob.plant, gains)
        rep = report(closed_loop(ctrl, prob, gains), prob, cert)
        bad = [words.get(c.name, c.name) for c in checks if not c.ok]
        status = "not_certified"
        msg = f"no certified answer after {r.spec.max_cuts} grid refinements; the best grid optimum violates: {'; '.join(bad) or 'stability'}.{ref_note}"
    elif info.get("status") is not None:  # convex path reported its own failure
        status, msg = info.pop("status"), info.pop("message", "") + ref_note
    else:
        statuses = [s.status for s in failed or []]
        if "infeasible" in statuses and nlp is not None:
            status, msg = _diagnose(r)
        elif "iteration_limit" in statuses:
            status, msg = "iteration_limit", "IPOPT reached its iteration limit from every start; try more tune.multistart or looser bounds."
        else:
            status, msg = "solver_error", f"IPOPT failed from every start ({', '.join(s.return_status for s in failed or [])}); try another tune.seed or tune.method."
        msg += ref_note
    return TuneResult(status, ctrl.name, gains, rep, None if gains is None else objective_value(r, gains), [],
                      checks_d, cert, ref_rep, r.reference_source, _clean(info), time.perf_counter() - t0, msg, spec_d)


def _check_dict(c: Check, words: Mapping[str, str]) -> dict[str, Any]:
    return {"name": c.name, "requirement": words.get(c.name, c.name), "ok": c.ok, "slack": c.slack}


def _clean(info: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(json_safe(info), default=str))


def _diagnose(r: Resolved) -> tuple[str, str]:
    """Explain infeasibility: minimise the total violation with one slack per constraint."""
    from .nlp import TunerNLP

    grids = initial_grids(r)
    el = TunerNLP(r.controller, r.problem.plant, r.fixed, r.free, r.bounds, r.constraints, grids,
                  r.objective_hz, r.omega0, r.noise_ref, 0.0, elastic=True)
    best = None
    for xg in start_points(r, max(2, r.spec.multistart)):
        sol = el.solve(np.concatenate([xg, np.ones(len(r.constraints))]))
        if sol.status == "optimal" and (best is None or sol.f < best.f):
            best = sol
    if best is None:
        return "solver_error", "IPOPT reported the problem infeasible, and the diagnosis failed too; try another tune.seed."
    slack = best.x[len(r.free):]
    if best.f <= 1e-7:
        return "solver_error", "IPOPT reported infeasibility, but a feasible grid point exists; try another tune.seed or more tune.multistart."
    by_name = {c.name: c for c in r.constraints}
    groups: dict[str, float] = {}
    for c, s in zip(r.constraints, slack):
        key = "bandwidth" if c.name.startswith("bandwidth") else c.name
        groups[key] = max(groups.get(key, 0.0), float(s))
    worst = [k for k, s in sorted(groups.items(), key=lambda kv: -kv[1]) if s > 1e-5]
    # what the least-violating design actually achieves, in the units of each target
    try:
        g = gains_at(r, _values(r, best.x[: len(r.free)]))
        rep = report(closed_loop(r.controller, r.problem, g), r.problem)
    except Exception:  # noqa: BLE001 - the words below fall back to the normalised miss
        rep = None
    parts = []
    for k in worst:
        c = by_name.get(k) or by_name.get("bandwidth_eq") or by_name["bandwidth_low"]
        parts.append(f"{c.words.split(' (')[0]} ({_achieved(k, rep, groups[k])})")
    at_bounds = []
    for n, x in zip(r.free, best.x[: len(r.free)]):
        lo, hi = r.bounds[n]
        if abs(x - math.log(hi)) < 1e-6:
            at_bounds.append(f"{n} at its upper bound {hi:g}")
        elif abs(x - math.log(lo)) < 1e-6:
            at_bounds.append(f"{n} at its lower bound {lo:g}")
    msg = "infeasible: these targets conflict and cannot all be met: " + "; ".join(parts) + "."
    if at_bounds:
        msg += " At the least-violating point " + ", ".join(at_bounds) + " (widen tune.bounds if that is allowed)."
    msg += (" Relax one of them: move tune.bandwidth_hz, or raise tune.noise_asd_max, tune.resonance_peak_db "
            "or tune.tracking_error_max, or free more gains.")
    return "infeasible", msg


def _achieved(name: str, rep: ControllerReport | None, slack: float) -> str:
    """How far the least-violating design is from one target, in words."""
    if rep is not None:
        if name == "bandwidth" and math.isfinite(rep.bandwidth_hz):
            return f"the closest design reaches {rep.bandwidth_hz:.4g} Hz"
        if name == "resonance_peak":
            return f"the closest design peaks at {rep.resonance_peak_db:.4g} dB"
        if name.startswith("noise:"):
            s = name.split(":", 1)[1]
            if s in rep.noise_asd_peak:
                return f"the closest design has {rep.noise_asd_peak[s]['asd']:.4g} N m"
        if name == "passivity":
            return f"the closest design has min Re Z = {rep.min_re_z:.3g} N m s/rad at {rep.min_re_z_hz:.3g} Hz"
    return f"missed by {100 * slack:.3g} % of the bound"
