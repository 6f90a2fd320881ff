"""The convex path: an add-on's alpha as a cone program (cvxpy + Clarabel).

For a DOB or AF around a fixed inner loop the characteristic polynomial does
not depend on alpha, and the numerators of Z and of every noise sensitivity
are affine in it. So on the frequency grid:

* passivity ``Re[N D*] = a(x) - alpha b(x) >= 0`` is linear in alpha; with
  ``passivity = "sos"`` it is imposed on the whole half-line instead, as
  ``a - alpha b = s0(x) + x s1(x)`` with sums of squares s0, s1 (Lukacs'
  theorem), two small PSD Gram matrices;
* each noise budget ``|t0 + alpha t1| <= B |d|`` is a second-order cone;
* the objective, the sum over the impedance band of ``|Z(jw)|`` relative to
  the inner loop's, is a sum of norms.

The answer is then decided exactly like every other (:func:`sea_tune.tuner.check_all`);
violations add grid points, and rounding past the exact passivity limit is
backed off to the largest confirmed alpha.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ._exact import Q
from .controllers import closed_loop_polys
from .analysis import closed_loop
from .passivity import _q, _sub, alpha_polys, largest_confirmed, nonnegative_on_halfline
from .poly import eval_jw, peval

if TYPE_CHECKING:
    from .tuner import Resolved

#: cvxpy status -> sea_tune status
CVXPY_STATUS: dict[str, str] = {
    "optimal": "optimal",
    "optimal_inaccurate": "optimal",  # still decided exactly afterwards
    "infeasible": "infeasible",
    "infeasible_inaccurate": "infeasible",
    "unbounded": "solver_error",
    "unbounded_inaccurate": "solver_error",
    "user_limit": "iteration_limit",
    "infeasible_or_unbounded": "infeasible",
    "solver_error": "solver_error",
}
TWO_PI = 2.0 * math.pi


def _cplx(p: Any, w: np.ndarray) -> np.ndarray:
    re, im = eval_jw([float(c) for c in p], w)
    return np.asarray(re, float) + 1j * np.asarray(im, float)


def solve_alpha(r: Resolved) -> tuple[dict[str, float] | None, dict[str, Any]]:
    """Optimal alpha of an add-on with everything else fixed, decided exactly afterwards."""
    import cvxpy as cp

    from .tuner import check_all, gains_at, initial_grids, refine_grids

    variant = "sos" if r.spec.convex_passivity == "sos" else "lp"
    nested = r.controller.nest(r.fixed | {"alpha": 0.0})
    a, b, p0, p1 = alpha_polys(r.controller, r.problem.plant, nested["inner"], nested["filter_hz"])
    af, bf = [float(c) for c in a], [float(c) for c in b]  # for the gridded rows
    lo, hi = r.bounds["alpha"]
    grids = initial_grids(r)
    info: dict[str, Any] = {"method": f"convex (cvxpy + Clarabel, passivity as {variant.upper()})", "rounds": []}
    w_obj = TWO_PI * r.objective_hz
    char = _cplx(p0.char, w_obj)
    z0, z1 = _cplx(p0.z_num, w_obj) / char, (_cplx(p1.z_num, w_obj) - _cplx(p0.z_num, w_obj)) / char
    scale = np.abs(z0)
    # only passivity, its margin and the noise of sensors alpha feeds depend on alpha
    moving = {"passivity", "passivity_margin"} | {
        f"noise:{s}" for s in r.controller.sensors if any(x != y for x, y in zip(_q(p0.t_num[s]), _q(p1.t_num[s])))
    }
    info["constant"] = [k.name for k in r.constraints if k.name not in moving]
    for rnd in range(r.spec.max_cuts + 1):
        alpha = cp.Variable(name="alpha")
        cons = [alpha >= lo, alpha <= hi]
        if r.spec.passive:
            if variant == "sos":
                cons += _sos_constraints(a, b, alpha)
            else:
                w = TWO_PI * grids["passivity"]
                x = w * w
                av, bv = peval(af, x), peval(bf, x)
                nrm = np.maximum(np.abs(av), np.abs(bv))
                nrm[nrm == 0] = 1.0
                cons.append((av - alpha * bv) / nrm >= 0)
        margin = next((k for k in r.constraints if k.name == "passivity_margin"), None)
        if margin is not None:  # Re[N D*] - m |D|^2 >= 0 on the margin band, affine in alpha
            w = TWO_PI * grids["passivity_margin"]
            x = w * w
            d2 = np.abs(_cplx(p0.char, w)) ** 2
            av, bv = peval(af, x) - margin.c * d2, peval(bf, x)
            # 10 ppm of the margin covers the curvature between grid points, so the exact check passes
            cons.append((av - alpha * bv) / d2 >= 1e-5 * margin.c)
        for con in r.constraints:
            if not con.name.startswith("noise:"):
                continue
            s = con.name.split(":", 1)[1]
            w = TWO_PI * grids[con.name]
            d = _cplx(p0.char, w)
            t0 = _cplx(p0.t_num[s], w) / d
            t1 = _cplx(p1.t_num[s], w) / d - t0
            bound = math.sqrt(con.c) * (1 - 1e-7)
            if np.all(np.abs(t1) == 0):
                continue
            re, im = t0.real + alpha * t1.real, t0.imag + alpha * t1.imag
            cons.append(cp.norm(cp.vstack([re, im]), 2, axis=0) <= bound)
        obj = cp.sum(cp.norm(cp.vstack([(z0.real + alpha * z1.real) / scale, (z0.imag + alpha * z1.imag) / scale]), 2, axis=0))
        prob = cp.Problem(cp.Minimize(obj), cons)
        t0c = time.perf_counter()
        try:
            prob.solve(solver=cp.CLARABEL)
            raw = str(prob.status)
        except cp.error.SolverError as exc:
            raw = f"solver_error: {exc}"
        status = CVXPY_STATUS.get(raw, "solver_error")
        info["rounds"].append({"status": raw, "solve_s": time.perf_counter() - t0c})
        if status != "optimal" or alpha.value is None:
            info.update(status=status, message=f"Clarabel returned {raw} for the alpha problem of {r.controller.name}.")
            return None, info
        val = float(np.clip(alpha.value, lo, hi))
        val = _back_off(val, a, b, lo) if r.spec.passive else val
        checks, stable = check_all(r, gains_at(r, {"alpha": val}))
        if stable and all(c.ok for c in checks):
            info["certified_round"] = rnd
            return {"alpha": val}, info
        refined = refine_grids(grids, checks)
        bad = [c.name for c in checks if not c.ok]
        const_bad = [n for n in bad if n in info["constant"]]
        if const_bad:
            words = "; ".join(k.words for k in r.constraints if k.name in const_bad)
            info.update(status="infeasible", message=f"infeasible: {words} does not depend on alpha and is not met; free more gains or relax it.")
            return None, info
        if not refined:
            info.update(status="not_certified", message=f"the convex answer alpha = {val:.6g} fails {bad} and no grid point can be added.")
            return None, info
    info.update(status="not_certified", message=f"no certified alpha after {r.spec.max_cuts} grid refinements.")
    return None, info


def _back_off(alpha: float, a: list[Any], b: list[Any], lo: float) -> float:
    """Largest float <= alpha with ``a - alpha b >= 0`` on the half-line (exact); solver tolerance may overshoot."""
    ok = lambda al: nonnegative_on_halfline(_sub(a, [Q(al) * c for c in b]))[0]  # noqa: E731
    if ok(alpha) or not ok(lo):
        return alpha  # already confirmed, or nothing passive in the box (the exact check reports it)
    return largest_confirmed(ok, lo, alpha)


def _sos_constraints(a: list[Any], b: list[Any], alpha: Any) -> list[Any]:
    """``a(x) - alpha b(x) = s0(x) + x s1(x)``, s0 and s1 sums of squares (x scaled to O(1))."""
    import cvxpy as cp

    from .poly import x_scale_pow2

    m = 0  # common powers of x carry no information
    while m < min(len(a), len(b)) - 1 and a[m] == 0 and b[m] == 0:
        m += 1
    a, b = a[m:], b[m:]
    n = max(len(a), len(b)) - 1
    e = x_scale_pow2(a)
    sc = [Q(2) ** (e * k) if e >= 0 else 1 / Q(2) ** (-e * k) for k in range(n + 1)]
    ak = [float(a[k] * sc[k]) if k < len(a) else 0.0 for k in range(n + 1)]
    bk = [float(b[k] * sc[k]) if k < len(b) else 0.0 for k in range(n + 1)]
    norm = max(max(abs(x) for x in ak), max(abs(x) for x in bk))
    ak = [x / norm for x in ak]
    bk = [x / norm for x in bk]
    d0, d1 = n // 2, (n - 1) // 2
    P0 = cp.Variable((d0 + 1, d0 + 1), PSD=True)
    cons = []
    P1 = cp.Variable((d1 + 1, d1 + 1), PSD=True) if n >= 1 else None
    for k in range(n + 1):
        expr = 0
        for i in range(max(0, k - d0), min(k, d0) + 1):
            expr = expr + P0[i, k - i]
        if P1 is not None:
            for i in range(max(0, k - 1 - d1), min(k - 1, d1) + 1):
                expr = expr + P1[i, k - 1 - i]
        cons.append(expr == ak[k] - alpha * bk[k])
    return cons


# ------------------------------------------------ cascaded PID: outer gains

OUTER = ("KPo", "KIo", "KDo")
PASSIVITY_EPS = 1e-5  # cos(phase Z) on the grid, and the relative tightening of magnitude bounds:
TIGHTEN = 1e-5  # margins that cover the curvature between grid points, so the exact check passes


def solve_cpid_outer(r: Resolved, start: Mapping[str, float]) -> tuple[dict[str, float] | None, dict[str, Any]]:
    """Polish the outer-loop gains of a cascaded PID for fixed inner gains, by sequential convex programming.

    ``start`` must satisfy the spec (an NLP answer): every step keeps it so.

    With K_Pi, K_Ii fixed, the characteristic polynomial, the torque transfer's
    numerator and the torque-noise numerator are affine in (K_Po, K_Io, K_Do),
    while Z's numerator, the velocity-noise numerator and ``char - k N_d`` (so
    ``1 - H``) do not depend on them. Passivity ``Re[N_z conj(char)] >= 0`` is
    therefore linear, and every magnitude bound ``|u(g)| <= c |char(g)|`` (or
    ``>=``) becomes a second-order cone once the norm on the non-convex side is
    replaced by its linear lower bound at the current point (a
    convex-concave step: each iterate stays feasible). The objective
    ``-mean log|char|`` is linearised in a trust region. The result is decided
    exactly like every other answer; violations add grid points.
    """
    import cvxpy as cp

    from .tuner import check_all, gains_at, initial_grids, objective_value, refine_grids

    ctrl, plant = r.controller, r.problem.plant
    free = [n for n in r.free if n in OUTER]
    held = [n for n in r.free if n not in OUTER]
    info: dict[str, Any] = {"method": "convex (cvxpy + Clarabel): sequential SOCP in the outer cascaded-PID gains",
                            "held_fixed": held, "rounds": [], "iterations": 0}
    if not free:
        info.update(status="solver_error", message="the convex cascaded-PID path optimises KPo, KIo, KDo; none of them is free")
        return None, info
    values = dict(start)
    base = {**r.fixed, **values}

    def polys(outer: Mapping[str, float]) -> Any:
        g = ctrl.nest({**base, **outer})
        return closed_loop_polys(ctrl.law(plant, g), plant.inertia, plant.damping, plant.stiffness)

    zero = {n: 0.0 for n in free}
    fixed_outer = {n: base[n] for n in OUTER if n not in free}
    p0 = polys({**zero, **fixed_outer})
    units = [polys({**zero, **fixed_outer, n: 1.0}) for n in free]
    grids = initial_grids(r)
    f0 = r.omega0 / TWO_PI
    if "tracking" in grids:  # the w -> 0 limit, well resolved here as 1 - H has exact zeros
        grids["tracking"] = np.unique(np.concatenate([[1e-6 * f0], grids["tracking"]]))

    def affine(attr: str, key: str | None, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        get = (lambda p: getattr(p, attr)) if key is None else (lambda p: getattr(p, attr)[key])  # noqa: E731
        c0 = _cplx(get(p0), w)
        cols = np.stack([_cplx(get(u), w) - c0 for u in units], axis=1)
        return c0, cols

    def expr(c0: np.ndarray, cols: np.ndarray, g: Any) -> tuple[Any, Any]:
        return c0.real + cp.matmul(cols.real, g), c0.imag + cp.matmul(cols.imag, g)

    lo = np.array([r.bounds[n][0] for n in free])
    hi = np.array([r.bounds[n][1] for n in free])
    cur = np.array([values[n] for n in free])
    best_f = f_start = objective_value(r, gains_at(r, values))
    rho = 2.0
    w_obj = TWO_PI * r.objective_hz
    d_obj0, d_obj = affine("char", None, w_obj)
    by = {c.name: c for c in r.constraints}
    for rnd in range(r.spec.max_cuts + 1):
        for _ in range(40):
            g = cp.Variable(len(free))
            cons = [g >= np.maximum(lo, cur / rho), g <= np.minimum(hi, cur * rho)]
            for name, con in by.items():
                if con.name == "bandwidth_eq" or name not in grids and not con.point:
                    continue
                w = TWO_PI * (np.array([con.lo_hz]) if con.point else grids[name])
                dc0, dcols = affine("char", None, w)
                d_re, d_im = expr(dc0, dcols, g)
                dk = dc0 + dcols @ cur
                lin_d = cp.multiply(dk.real / np.abs(dk), d_re) + cp.multiply(dk.imag / np.abs(dk), d_im)  # <= |char(g)|
                if name in ("passivity", "passivity_margin"):
                    nz = _cplx(p0.z_num, w)
                    re = cp.multiply(nz.real, d_re) + cp.multiply(nz.imag, d_im)  # Re[N_z conj(char)]
                    if name == "passivity":
                        cons.append(re / np.abs(nz * dk) >= PASSIVITY_EPS)
                    else:
                        cons.append(re - con.c * (cp.square(d_re) + cp.square(d_im)) >= 0)
                    continue
                if name.startswith("bandwidth") or name == "resonance_peak":
                    u0, ucols = affine("h_num", None, w)
                elif name.startswith("noise:"):
                    u0, ucols = affine("t_num", name.split(":", 1)[1], w)
                elif name == "tracking":
                    e0, ecols = affine("char", None, w)
                    h0, hcols = affine("h_num", None, w)
                    u0, ucols = e0 - h0, ecols - hcols
                else:  # pragma: no cover - every constraint kind is handled above
                    raise AssertionError(name)
                u_re, u_im = expr(u0, ucols, g)
                if con.extra_a is not None:  # tracking against the reference curve: c(w) = |1 - H_ref|
                    x = w * w
                    ratio = np.sqrt(np.polyval([float(v) for v in con.extra_b][::-1], x) / np.polyval([float(v) for v in con.extra_a][::-1], x))
                    bound = ratio * math.sqrt(con.c)
                else:
                    bound = np.full(w.size, math.sqrt(con.c))
                # each row normalised by |char| and by its bound, so that every row is O(1) for the solver
                scale = np.abs(dk)
                su = scale * bound
                if con.sense == "<=":
                    mag = cp.norm(cp.vstack([u_re / su, u_im / su]), 2, axis=0)
                    cons.append(mag <= (1 - TIGHTEN) * (lin_d / scale))
                else:
                    uk = u0 + ucols @ cur
                    lin_u = cp.multiply(uk.real / np.abs(uk), u_re) + cp.multiply(uk.imag / np.abs(uk), u_im)
                    cons.append(lin_u / su >= (1 + TIGHTEN) * cp.norm(cp.vstack([d_re / scale, d_im / scale]), 2, axis=0))
            dk_obj = d_obj0 + d_obj @ cur
            ob_re, ob_im = expr(d_obj0, d_obj, g)
            # maximise the linearised mean log|char| over the objective band
            lin = cp.sum(cp.multiply(dk_obj.real / np.abs(dk_obj) ** 2, ob_re) + cp.multiply(dk_obj.imag / np.abs(dk_obj) ** 2, ob_im))
            prob = cp.Problem(cp.Maximize(lin / w_obj.size), cons)
            try:
                prob.solve(solver=cp.CLARABEL)
                raw = str(prob.status)
            except cp.error.SolverError as exc:
                raw = f"solver_error: {exc}"
            info["iterations"] += 1
            status = CVXPY_STATUS.get(raw, "solver_error")
            if status != "optimal" or g.value is None:
                info.setdefault("step_failures", []).append(raw)
                if rho > 1.001:
                    rho = 1.0 + (rho - 1.0) / 4
                    continue
                if info["iterations"] == 1:
                    info.update(status=status, message=f"Clarabel returned {raw} in the cascaded-PID outer-gain step.")
                    return None, info
                break  # the trust region has collapsed: no further progress from this point
            trial = np.clip(np.asarray(g.value, float), lo, hi)
            tv = {**values, **dict(zip(free, trial))}
            try:
                tg = gains_at(r, tv)
                f_new = objective_value(r, tg)
                stable = bool(np.all(closed_loop(ctrl, r.problem, tg).H.poles().real < 0))
            except Exception:  # noqa: BLE001 - an invalid trial point is a rejected step
                f_new, stable = math.inf, False
            if stable and f_new < best_f - 1e-9:
                cur, values, best_f = trial, tv, f_new
                rho = min(rho * 1.5, 4.0)
            else:
                rho = 1.0 + (rho - 1.0) / 4
            if rho < 1.0 + 1e-4:
                break
        checks, stable = check_all(r, gains_at(r, values))
        info["rounds"].append({"objective": best_f, "violated": [c.name for c in checks if not c.ok]})
        if stable and all(c.ok for c in checks):
            info["certified_round"] = rnd
            return values, info
        if not refine_grids(grids, checks):
            break
        # restart from the feasible start on the refined grid: the steps keep feasibility only from a feasible point
        values, cur, best_f, rho = dict(start), np.array([start[n] for n in free]), f_start, 2.0
    info.update(status="not_certified", message="the convex cascaded-PID path found no point that passes every exact check.")
    return None, info
