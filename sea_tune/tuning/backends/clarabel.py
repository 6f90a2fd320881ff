"""The convex backends (cvxpy + Clarabel): an add-on's alpha, and the cascaded PID's outer gains.

**An add-on's alpha.** For a DOB or AF around a fixed inner loop the
characteristic polynomial does not depend on alpha, and the numerators of Z
and of every noise sensitivity are affine in it. So on the frequency grid:

* passivity ``Re[N D*] = a(x) - alpha b(x) >= 0`` is linear in alpha; with
  ``passivity = "sos"`` it is imposed on the whole half-line instead, as
  ``a - alpha b = s0(x) + x s1(x)`` with sums of squares s0, s1 (Lukacs'
  theorem), two small PSD Gram matrices;
* each noise budget ``|t0 + alpha t1| <= B |d|`` is a second-order cone;
* the objective, the weighted sum over the impedance band's nodes of ``|Z(jw)|`` relative to
  the inner loop's, is a sum of norms.

Rounding past the exact passivity limit is backed off to the largest
confirmed alpha.

**The cascaded PID's outer gains**, polishing a feasible NLP answer by
sequential convex programming; see :class:`ClarabelCpidOuter`.

Either answer is then decided exactly like every other, by the cutting-plane
loop (:mod:`sea_tune.tuning.loop`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...analysis.alpha import alpha_polys
from ...analysis.loops import build_closed_loop
from ...exact.passivity import largest_confirmed, shift_is_nonnegative
from ...exact.poly import eval_jw, peval
from ...exact.rational import Q, to_exact
from ...exact.roots import x_scale_pow2
from ...model.controllers import Addon, closed_loop_polys
from ...status import Status
from ...units import TWO_PI
from ..check import Check
from ..constraints import BANDWIDTH_KINDS, Constraint, ConstraintKind
from ..formulation import RUN_DEFAULTS, Resolved, RunOptions, gains_at, objective_value
from ..tolerances import TOLERANCES
from .base import Backend, BackendResult, Session

#: cvxpy status -> sea_tune status
CVXPY_STATUS: dict[str, Status] = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.OPTIMAL,  # still decided exactly afterwards
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    "unbounded": Status.SOLVER_ERROR,
    "unbounded_inaccurate": Status.SOLVER_ERROR,
    "user_limit": Status.ITERATION_LIMIT,
    "infeasible_or_unbounded": Status.INFEASIBLE,
    "solver_error": Status.SOLVER_ERROR,
}


def _cplx(p: Any, w: np.ndarray) -> np.ndarray:
    re, im = eval_jw([float(c) for c in p], w)
    return np.asarray(re, float) + 1j * np.asarray(im, float)


def _solve(prob: Any) -> str:
    """Solve a cvxpy problem with Clarabel; the raw status (a solver exception becomes one)."""
    import cvxpy as cp

    try:
        prob.solve(solver=cp.CLARABEL)
        return str(prob.status)
    except cp.error.SolverError as exc:
        return f"solver_error: {exc}"


# ------------------------------------------------------------- add-on alpha


class _AlphaSession(Session):
    def __init__(self, backend: ClarabelAlpha, r: Resolved) -> None:
        self.backend, self.r = backend, r
        self.variant = "sos" if r.spec.convex_passivity == "sos" else "lp"
        nested = r.controller.nest(r.fixed | {"alpha": 0.0})
        self.a, self.b, self.p0, self.p1 = alpha_polys(r.controller, r.problem.plant, nested["inner"], nested["filter_hz"])
        self.af, self.bf = [float(c) for c in self.a], [float(c) for c in self.b]  # for the gridded rows
        self.lo, self.hi = r.bounds["alpha"]
        self.info = {"method": f"convex (cvxpy + Clarabel, passivity as {self.variant.upper()})"}
        p0, p1 = self.p0, self.p1
        # only passivity, its margin and the noise of sensors alpha feeds depend on alpha
        fed = {s for s in r.controller.sensors if any(x != y for x, y in zip(to_exact(p0.t_num[s]), to_exact(p1.t_num[s])))}
        moving = {k.name for k in r.constraints if k.passivity_like or (k.kind is ConstraintKind.NOISE and k.sensor in fed)}
        self.constant = tuple(k.name for k in r.constraints if k.name not in moving)
        self.info["constant"] = list(self.constant)

    def round(self, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        import cvxpy as cp

        r, p0, p1 = self.r, self.p0, self.p1
        w_obj = TWO_PI * r.objective_hz
        char = _cplx(p0.char, w_obj)
        z0, z1 = _cplx(p0.z_num, w_obj) / char, (_cplx(p1.z_num, w_obj) - _cplx(p0.z_num, w_obj)) / char
        scale = np.abs(z0)
        alpha = cp.Variable(name="alpha")
        cons = [alpha >= self.lo, alpha <= self.hi]
        if r.spec.passive:
            if self.variant == "sos":
                cons += _sos_constraints(self.a, self.b, alpha)
            else:
                w = TWO_PI * grids[ConstraintKind.PASSIVITY.value]
                x = w * w
                av, bv = peval(self.af, x), peval(self.bf, x)
                nrm = np.maximum(np.abs(av), np.abs(bv))
                nrm[nrm == 0] = 1.0
                cons.append((av - alpha * bv) / nrm >= 0)
        margin = next((k for k in r.constraints if k.kind is ConstraintKind.PASSIVITY_MARGIN), None)
        if margin is not None:  # Re[N D*] - m |D|^2 >= 0 on the margin band, affine in alpha
            w = TWO_PI * grids[margin.name]
            x = w * w
            d2 = np.abs(_cplx(p0.char, w)) ** 2
            av, bv = peval(self.af, x) - margin.c * d2, peval(self.bf, x)
            cons.append((av - alpha * bv) / d2 >= TOLERANCES.alpha_margin * margin.c)
        for con in r.constraints:
            if con.kind is not ConstraintKind.NOISE:
                continue
            s = con.sensor
            w = TWO_PI * grids[con.name]
            d = _cplx(p0.char, w)
            t0 = _cplx(p0.t_num[s], w) / d
            t1 = _cplx(p1.t_num[s], w) / d - t0
            bound = math.sqrt(con.c) * (1 - TOLERANCES.alpha_noise)
            if np.all(np.abs(t1) == 0):
                continue
            re, im = t0.real + alpha * t1.real, t0.imag + alpha * t1.imag
            cons.append(cp.norm(cp.vstack([re, im]), 2, axis=0) <= bound)
        obj = cp.sum(cp.multiply(r.objective_w, cp.norm(cp.vstack([(z0.real + alpha * z1.real) / scale, (z0.imag + alpha * z1.imag) / scale]), 2, axis=0)))
        t0c = time.perf_counter()
        raw = _solve(cp.Problem(cp.Minimize(obj), cons))
        status = self.backend.map_status(raw)
        rinfo = {"status": raw, "solve_s": time.perf_counter() - t0c}
        if status != Status.OPTIMAL or alpha.value is None:
            msg = f"Clarabel returned {raw} for the alpha problem of {r.controller.name}."
            return BackendResult(status if status != Status.OPTIMAL else Status.SOLVER_ERROR, (), (raw,), self.constant, msg, rinfo)
        val = float(np.clip(alpha.value, self.lo, self.hi))
        val = _back_off(val, self.a, self.b, self.lo) if r.spec.passive else val
        return BackendResult(Status.OPTIMAL, ({"alpha": val},), (raw,), self.constant, "", rinfo)


class ClarabelAlpha(Backend):
    """An add-on's alpha alone as a cone program; passivity exactly as SOS, or on the grid as an LP."""

    name = "clarabel-alpha"
    method = "convex"
    accepts = "alpha"
    #: on the sampled loop the characteristic polynomial depends on alpha: not convex
    models = frozenset({"ideal"})
    STATUS_MAP = CVXPY_STATUS

    def applies(self, r: Resolved) -> bool:
        return isinstance(r.controller, Addon) and r.free == ["alpha"] and poses_everything(r)

    def session(self, r: Resolved, start: Mapping[str, float] | None = None, *, opts: RunOptions = RUN_DEFAULTS,
                cache: Any = None) -> Session:
        return _AlphaSession(self, r)


def poses_everything(r: Resolved) -> bool:
    """Whether the convex formulations pose all of ``r``: they have no noise penalty and no RMS bound, only the mean
    objective and no impedance excess (:func:`unposed`)."""
    return not unposed(r)


def unposed(r: Resolved) -> str:
    """What of ``r`` the convex formulations do not pose, in words for the refusal ("" if nothing)."""
    if r.spec.noise_weight != 0 or any(c.integral for c in r.constraints):
        return "neither tune.noise_weight nor tune.noise_rms_max"
    if r.spec.objective != "mean_db":
        return f'no tune.objective but "mean_db" (got "{r.spec.objective}")'
    if any(c.uses_reference_z for c in r.constraints):
        return "no tune.impedance_excess_db"
    return ""


def _back_off(alpha: float, a: list[Any], b: list[Any], lo: float) -> float:
    """Largest float <= alpha with ``a - alpha b >= 0`` on the half-line (exact); solver tolerance may overshoot."""
    ok = lambda al: shift_is_nonnegative(a, b, al)  # noqa: E731
    if ok(alpha) or not ok(lo):
        return alpha  # already confirmed, or nothing passive in the box (the exact check reports it)
    return largest_confirmed(ok, lo, alpha)


def _sos_constraints(a: list[Any], b: list[Any], alpha: Any) -> list[Any]:
    """``a(x) - alpha b(x) = s0(x) + x s1(x)``, s0 and s1 sums of squares (x scaled to O(1))."""
    import cvxpy as cp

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


class _CpidOuterSession(Session):
    def __init__(self, backend: ClarabelCpidOuter, r: Resolved, start: Mapping[str, float]) -> None:
        self.backend, self.r = backend, r
        ctrl, plant = r.controller, r.problem.plant
        self.free = [n for n in r.free if n in OUTER]
        held = [n for n in r.free if n not in OUTER]
        self.info = {"method": "convex (cvxpy + Clarabel): sequential SOCP in the outer cascaded-PID gains",
                     "held_fixed": held, "iterations": 0}
        self.x0 = dict(start)
        base = {**r.fixed, **self.x0}

        def polys(outer: Mapping[str, float]) -> Any:
            g = ctrl.nest({**base, **outer})
            return closed_loop_polys(ctrl.law(plant, g), plant.inertia, plant.damping, plant.stiffness)

        zero = {n: 0.0 for n in self.free}
        fixed_outer = {n: base[n] for n in OUTER if n not in self.free}
        self.p0 = polys({**zero, **fixed_outer})
        self.units = [polys({**zero, **fixed_outer, n: 1.0}) for n in self.free]
        self.lo = np.array([r.bounds[n][0] for n in self.free])
        self.hi = np.array([r.bounds[n][1] for n in self.free])
        self.f_start = objective_value(r, gains_at(r, self.x0)) if self.free else math.inf

    def prepare(self, grids: dict[str, np.ndarray]) -> None:
        f0 = self.r.omega0 / TWO_PI
        tracking = ConstraintKind.TRACKING.value
        if tracking in grids:  # the w -> 0 limit, well resolved here as 1 - H has exact zeros
            grids[tracking] = np.unique(np.concatenate([[1e-6 * f0], grids[tracking]]))

    def _affine(self, attr: str, key: str | None, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        get = (lambda p: getattr(p, attr)) if key is None else (lambda p: getattr(p, attr)[key])  # noqa: E731
        c0 = _cplx(get(self.p0), w)
        cols = np.stack([_cplx(get(u), w) - c0 for u in self.units], axis=1)
        return c0, cols

    def _numerator(self, con: Constraint, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The numerator ``u`` of a magnitude bound ``|u| (<= or >=) c |char|`` at ``w``, affine in the outer gains."""
        if con.kind in BANDWIDTH_KINDS or con.kind is ConstraintKind.RESONANCE_PEAK:
            return self._affine("h_num", None, w)
        if con.kind is ConstraintKind.NOISE:
            return self._affine("t_num", con.sensor, w)
        if con.kind is ConstraintKind.TRACKING:
            e0, ecols = self._affine("char", None, w)
            h0, hcols = self._affine("h_num", None, w)
            return e0 - h0, ecols - hcols
        raise AssertionError(con.name)  # pragma: no cover - every constraint kind is handled above

    def _rows(self, con: Constraint, w: np.ndarray, g: Any, cur: np.ndarray) -> Any:
        """One constraint's convex rows at ``w``, linearised at ``cur`` where it is not convex."""
        import cvxpy as cp

        eps = TOLERANCES.socp_strict
        dc0, dcols = self._affine("char", None, w)
        d_re, d_im = _expr(dc0, dcols, g)
        dk = dc0 + dcols @ cur
        if con.passivity_like:
            nz = _cplx(self.p0.z_num, w)
            re = cp.multiply(nz.real, d_re) + cp.multiply(nz.imag, d_im)  # Re[N_z conj(char)]
            if con.kind is ConstraintKind.PASSIVITY:
                return re / np.abs(nz * dk) >= eps
            return re - con.c * (cp.square(d_re) + cp.square(d_im)) >= 0
        lin_d = cp.multiply(dk.real / np.abs(dk), d_re) + cp.multiply(dk.imag / np.abs(dk), d_im)  # <= |char(g)|
        u0, ucols = self._numerator(con, w)
        u_re, u_im = _expr(u0, ucols, g)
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
            return mag <= (1 - eps) * (lin_d / scale)
        uk = u0 + ucols @ cur
        lin_u = cp.multiply(uk.real / np.abs(uk), u_re) + cp.multiply(uk.imag / np.abs(uk), u_im)
        return lin_u / su >= (1 + eps) * cp.norm(cp.vstack([d_re / scale, d_im / scale]), 2, axis=0)

    def _step_problem(self, grids: Mapping[str, np.ndarray], cur: np.ndarray, rho: float) -> tuple[Any, Any]:
        """The trust-region step from ``cur``: the variable and the problem (the linearised mean log|char|, maximised)."""
        import cvxpy as cp

        r = self.r
        g = cp.Variable(len(self.free))
        cons = [g >= np.maximum(self.lo, cur / rho), g <= np.minimum(self.hi, cur * rho)]
        for con in r.constraints:
            if con.equality or con.name not in grids and not con.point:
                continue
            cons.append(self._rows(con, TWO_PI * (np.array([con.lo_hz]) if con.point else grids[con.name]), g, cur))
        d_obj0, d_obj = self._affine("char", None, TWO_PI * r.objective_hz)
        dk_obj = d_obj0 + d_obj @ cur
        ob_re, ob_im = _expr(d_obj0, d_obj, g)
        # maximise the linearised mean log|char| over the objective band
        wt = r.objective_w / np.abs(dk_obj) ** 2
        lin = cp.sum(cp.multiply(wt * dk_obj.real, ob_re) + cp.multiply(wt * dk_obj.imag, ob_im))
        return g, cp.Problem(cp.Maximize(lin), cons)

    def _trial(self, values: Mapping[str, float], trial: np.ndarray) -> tuple[dict[str, float], float, bool]:
        """The free values of a step, their objective, and whether the loop is stable there."""
        r = self.r
        tv = {**values, **dict(zip(self.free, trial))}
        try:
            tg = gains_at(r, tv)
            f_new = objective_value(r, tg)
            stable = bool(np.all(build_closed_loop(r.controller, r.problem, tg).H.poles().real < 0))
        except Exception:  # noqa: BLE001 - an invalid trial point is a rejected step
            f_new, stable = math.inf, False
        return tv, f_new, stable

    def round(self, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        """Trust-region steps from the feasible start (each round restarts there on the refined grid)."""
        if not self.free:
            return BackendResult(Status.SOLVER_ERROR, message="the convex cascaded-PID path optimises KPo, KIo, KDo; none of them is free")
        # the steps keep feasibility only from a feasible point: every round restarts from the start
        values, cur, best_f, rho = dict(self.x0), np.array([self.x0[n] for n in self.free]), self.f_start, 2.0
        raws: list[str] = []
        for _ in range(40):
            g, prob = self._step_problem(grids, cur, rho)
            raw = _solve(prob)
            self.info["iterations"] += 1
            status = self.backend.map_status(raw)
            if status != Status.OPTIMAL or g.value is None:
                self.info.setdefault("step_failures", []).append(raw)
                raws.append(raw)
                if rho > 1.001:
                    rho = 1.0 + (rho - 1.0) / 4
                    continue
                if self.info["iterations"] == 1:
                    return BackendResult(status if status != Status.OPTIMAL else Status.SOLVER_ERROR, (), tuple(raws),
                                         message=f"Clarabel returned {raw} in the cascaded-PID outer-gain step.")
                break  # the trust region has collapsed: no further progress from this point
            trial = np.clip(np.asarray(g.value, float), self.lo, self.hi)
            tv, f_new, stable = self._trial(values, trial)
            if stable and f_new < best_f - 1e-9:
                cur, values, best_f = trial, tv, f_new
                rho = min(rho * 1.5, 4.0)
            else:
                rho = 1.0 + (rho - 1.0) / 4
            if rho < 1.0 + 1e-4:
                break
        return BackendResult(Status.OPTIMAL, (values,), tuple(raws), info={"objective": best_f})


def _expr(c0: np.ndarray, cols: np.ndarray, g: Any) -> tuple[Any, Any]:
    """The real and imaginary parts of ``c0 + cols g``, affine in the cvxpy variable ``g``."""
    import cvxpy as cp

    return c0.real + cp.matmul(cols.real, g), c0.imag + cp.matmul(cols.imag, g)


class ClarabelCpidOuter(Backend):
    """Sequential SOCP in the cascaded PID's outer gains (K_Po, K_Io, K_Do), polishing a feasible start.

    With K_Pi, K_Ii fixed, the characteristic polynomial, the torque
    transfer's numerator and the torque-noise numerator are affine in
    (K_Po, K_Io, K_Do), while Z's numerator, the velocity-noise numerator and
    ``char - k N_d`` (so ``1 - H``) do not depend on them. Passivity
    ``Re[N_z conj(char)] >= 0`` is therefore linear, and every magnitude bound
    ``|u(g)| <= c |char(g)|`` (or ``>=``) becomes a second-order cone once the
    norm on the non-convex side is replaced by its linear lower bound at the
    current point (a convex-concave step: each iterate stays feasible). The
    objective ``-mean log|char|`` (on the impedance band's nodes) is linearised in a trust region.
    """

    name = "clarabel-cpid-outer"
    method = "convex"
    accepts = "outer"
    needs_start = True
    #: on the sampled loop passivity is not linear in the outer gains
    models = frozenset({"ideal"})
    STATUS_MAP = CVXPY_STATUS

    def applies(self, r: Resolved) -> bool:
        return r.controller.name == "cpid" and poses_everything(r)

    def session(self, r: Resolved, start: Mapping[str, float] | None = None, *, opts: RunOptions = RUN_DEFAULTS,
                cache: Any = None) -> Session:
        if start is None:
            raise ValueError("the cascaded-PID outer-gain backend polishes a feasible start; give one")
        return _CpidOuterSession(self, r, start)
