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
from typing import TYPE_CHECKING, Any

import numpy as np

from ._exact import Q
from .controllers import ExactPlant, _exact, closed_loop_polys
from .passivity import _q, _sub, nonnegative_on_halfline
from .poly import eval_jw, psub, re_product_conj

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


def _polys_at(r: Resolved, alpha: int) -> Any:
    ep = ExactPlant(r.problem.plant)
    g = r.controller.nest({**{k: Q(v) for k, v in r.fixed.items()}, "alpha": Q(alpha)})
    g = _exact(g)
    return closed_loop_polys(r.controller.law(ep, g), ep.inertia, ep.damping, ep.stiffness)


def _cplx(p: Any, w: np.ndarray) -> np.ndarray:
    re, im = eval_jw([float(c) for c in p], w)
    return np.asarray(re, float) + 1j * np.asarray(im, float)


def solve_alpha(r: Resolved) -> tuple[dict[str, float] | None, dict[str, Any]]:
    """Optimal alpha of an add-on with everything else fixed, decided exactly afterwards."""
    import cvxpy as cp

    from .tuner import check_all, gains_at, initial_grids

    variant = "sos" if r.spec.convex_passivity == "sos" else "lp"
    p0, p1 = _polys_at(r, 0), _polys_at(r, 1)
    a = _q(re_product_conj(p0.z_num, p0.char))
    b = _q(psub(a, re_product_conj(p1.z_num, p0.char)))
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
                av = np.array([float(sum(float(c) * xi**k for k, c in enumerate(a))) for xi in x])
                bv = np.array([float(sum(float(c) * xi**k for k, c in enumerate(b))) for xi in x])
                nrm = np.maximum(np.abs(av), np.abs(bv))
                nrm[nrm == 0] = 1.0
                cons.append((av - alpha * bv) / nrm >= 0)
        margin = next((k for k in r.constraints if k.name == "passivity_margin"), None)
        if margin is not None:  # Re[N D*] - m |D|^2 >= 0 on the margin band, affine in alpha
            w = TWO_PI * grids["passivity_margin"]
            x = w * w
            d2 = np.abs(_cplx(p0.char, w)) ** 2
            av = np.array([float(sum(float(c) * xi**k for k, c in enumerate(a))) for xi in x]) - margin.c * d2
            bv = np.array([float(sum(float(c) * xi**k for k, c in enumerate(b))) for xi in x])
            cons.append((av - alpha * bv) / d2 >= 0)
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
            re = cp.hstack([t0.real[i] + alpha * t1.real[i] for i in range(w.size)])
            im = cp.hstack([t0.imag[i] + alpha * t1.imag[i] for i in range(w.size)])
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
        added = 0
        for c in checks:
            if not c.ok and c.violations and c.name in grids:
                grids[c.name] = np.unique(np.concatenate([grids[c.name], c.violations]))
                added += len(c.violations)
        if added == 0:
            bad = [c.name for c in checks if not c.ok]
            info.update(status="not_certified", message=f"the convex answer alpha = {val:.6g} fails {bad} and no grid point can be added.")
            return None, info
    info.update(status="not_certified", message=f"no certified alpha after {r.spec.max_cuts} grid refinements.")
    return None, info


def _back_off(alpha: float, a: list[Any], b: list[Any], lo: float) -> float:
    """Largest float <= alpha with ``a - alpha b >= 0`` on the half-line (exact); solver tolerance may overshoot."""
    ok = lambda al: nonnegative_on_halfline(_sub(a, [Q(al) * c for c in b]))[0]  # noqa: E731
    if ok(alpha):
        return alpha
    good = lo
    if not ok(good):
        return alpha  # nothing passive in the box; the exact check reports it
    bad = alpha
    while bad - good > 1e-13 * max(1.0, bad):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good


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
