"""The NLP backend: gain tuning with CasADi and IPOPT, for any set of free gains.

The control law is evaluated on CasADi symbols through the same code that
builds numeric closed loops (:mod:`sea_tune.controllers`), and every
constraint of :mod:`sea_tune.constraints` is sampled on its frequency grid.
For a well-scaled problem:

* the decision variables are the logarithms of the free gains;
* frequencies are normalised by the target bandwidth (``x = (w/w0)^2``);
* every constraint is a dimensionless ratio, normalised by its bound
  (``ratio/c - 1``), or ``cos(phase Z)`` for passivity;
* stability is Routh's first column of the frequency-normalised monic
  characteristic polynomial.
"""

from __future__ import annotations

import copy
import hashlib
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...analysis.metrics import total_noise_rms
from ...analysis.summary import LoopSummary, summarize
from ...analysis.sampled import SampledLoop, loop_fractions
from ...analysis.series import hold as _hold
from ...exact.discrete import cayley_delta, delta_power
from ...model.zoh import zoh_plant_delta
from ...design.rules import closed_loop
from ...exact.poly import padd, peval, pmul, pscale, routh_column
from ...model.implementation import DiscreteLaw, SampledOps
from ...model.controllers import closed_loop_polys
from ...status import Status
from ...units import TWO_PI
from ..formulation import Constraint, Resolved, gains_at, initial_grids, sampled_quantities, start_points, values_from_log, x_polys
from ..tolerances import TOLERANCES
from ..verify import Check
from .base import Backend, BackendResult, Session

#: IPOPT's return_status -> sea_tune status
IPOPT_STATUS: dict[str, Status] = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.OPTIMAL,
    "Feasible_Point_Found": Status.SOLVER_ERROR,  # a feasibility-mode exit, not an optimum
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Restoration_Failed": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_WallTime_Exceeded": Status.ITERATION_LIMIT,
    "Search_Direction_Becomes_Too_Small": Status.SOLVER_ERROR,
    "Diverging_Iterates": Status.SOLVER_ERROR,
    "User_Requested_Stop": Status.SOLVER_ERROR,
    "Error_In_Step_Computation": Status.SOLVER_ERROR,
    "Not_Enough_Degrees_Of_Freedom": Status.SOLVER_ERROR,
    "Invalid_Problem_Definition": Status.SOLVER_ERROR,
    "Invalid_Option": Status.SOLVER_ERROR,
    "Invalid_Number_Detected": Status.SOLVER_ERROR,
    "Unrecoverable_Exception": Status.SOLVER_ERROR,
    "NonIpopt_Exception_Thrown": Status.SOLVER_ERROR,
    "Insufficient_Memory": Status.SOLVER_ERROR,
    "Internal_Error": Status.SOLVER_ERROR,
}

GRID_SLOTS = 24  # spare grid points per constraint for cutting planes
PHASE1_FEASIBLE = 1e-7  # total slack of the elastic problem below which its point is feasible on the grid


@dataclass
class GridState:
    """One trajectory's grid: the NLP's parameters, the constraint bounds, and the slots of each constraint in use.

    A spare slot's rows are free (bounds at infinity) until a cut fills it:
    copies of an active row would make the constraints degenerate (IPOPT
    then took 57 iterations instead of 19 on the default cascaded PID).
    """

    p: np.ndarray
    used: dict[str, int]
    lbg: np.ndarray
    ubg: np.ndarray

    def copy(self) -> GridState:
        return GridState(self.p.copy(), dict(self.used), self.lbg.copy(), self.ubg.copy())


@dataclass
class NLPSolution:
    """One IPOPT run."""

    status: Status
    return_status: str
    x: np.ndarray
    f: float
    iterations: int
    lam_g: np.ndarray | None = None


def _limit_at_zero(a: Sequence[Any], b: Sequence[Any]) -> Any | None:
    """``lim_{x->0} a(x)/b(x)`` when both start at the same power of x, else None."""
    import casadi as ca

    def first(p: Sequence[Any]) -> int | None:
        return next((i for i, c in enumerate(p) if not ca.SX(c).is_zero()), None)

    ia, ib = first(a), first(b)
    if ia is None or ib is None or ia != ib:
        return None
    return a[ia] / b[ib]


class TunerNLP:
    """The NLP of one resolved problem on its grids; solve it from several starts.

    Parameters
    ----------
    r : Resolved
        The problem, on its model: the ideal loop's constraints are
        polynomials in ``x = w^2`` (:class:`_PolyTerms`), the sampled loop's
        products of its fractions at the grid frequencies (:class:`_SampledTerms`).
    grids : dict
        ``{constraint name: frequencies in Hz}`` for the banded constraints.
    elastic : bool
        Build the elastic (phase-1) problem instead: one slack per constraint
        group, minimising their sum; used to explain infeasibility.
    """

    def __init__(self, r: Resolved, grids: Mapping[str, np.ndarray], *, elastic: bool = False) -> None:
        import casadi as ca  # loaded by the backend that uses it, not by `import sea_tune`

        self.free = list(r.free)
        self.constraints = list(r.constraints)
        bounds, omega0 = r.bounds, r.omega0
        n = len(self.free)
        y = ca.SX.sym("logk", n)
        flat: dict[str, Any] = dict(r.fixed)
        for i, name in enumerate(self.free):
            flat[name] = ca.exp(y[i])
        terms: _PolyTerms | _SampledTerms = _PolyTerms(r, flat) if r.model == "ideal" else _SampledTerms(r, flat)
        # banded constraints sample at parameters (each point's data: x = (w/w0)^2 for the ideal loop,
        # the powers of z - 1, the hold and the delay for the sampled one), so that grid cuts fill
        # spare slots instead of rebuilding the solver
        self._slots: dict[str, tuple[int, int, int, int]] = {}  # name -> (offset, used, size, width)
        # name -> (first row, lower, upper) of each block of `size` rows: one block per scenario the
        # constraint is evaluated in, and per side of the elastic problem's equality
        self._rows: dict[str, list[tuple[int, float, float]]] = {}
        # every constraint's bound c, and the noise weight, are parameters too: one NLP serves a sweep of
        # budgets (build_nlp's cache), with the same floating-point graph as a fresh build
        cpar = ca.SX.sym("c", len(self.constraints))
        wpar = ca.SX.sym("noise_weight")
        params: list[Any] = [cpar]
        p0: list[float] = [float(con.c) for con in self.constraints]
        groups: list[Any] = []
        self.group_names: list[str] = []
        lbg: list[float] = []
        ubg: list[float] = []
        slack = ca.SX.sym("slack", len(self.constraints)) if elastic else None
        self.constant: list[str] = []
        for gi, con in enumerate(self.constraints):
            if con.integral:  # noise_rms: one row, the total noise PSD on fixed quadrature nodes
                sig = {sn: r.problem.sensors.sigma(sn) for sn in r.controller.sensors}
                total = sum(terms.mean_asd2(sn, sig[sn], r.rms_hz, r.rms_w) for sn in r.controller.sensors)
                expr, lo, hi = total / cpar[gi] - 1.0, -ca.inf, -TOLERANCES.quadrature
                probe = total
            else:
                if con.point:
                    a, b, zn2 = terms.at(con, ca.DM(terms.point_data(np.array([con.lo_hz]))))
                else:
                    g = np.asarray(grids[con.name], float)
                    data = _slot_data(terms, g)
                    size, width = data.shape
                    xh = ca.SX.sym(f"x_{gi}", size, width)
                    self._slots[con.name] = (len(p0), g.size, size, width)
                    params.append(ca.vec(xh))
                    p0 += list(data.flatten(order="F"))  # ca.vec stacks columns
                    a, b, zn2 = terms.at(con, xh)
                if con.passivity_like:
                    expr = (a - cpar[gi] * b) / ca.sqrt(zn2 * b)
                    lo, hi = TOLERANCES.grid_strict, ca.inf
                    probe = ca.vertcat(a / ca.sqrt(zn2 * b), ca.sqrt(b / zn2))  # expr = first - c second
                else:
                    ratio = a / b
                    probe = ratio
                    if con.sense == ">=":
                        expr, lo, hi = ratio / cpar[gi] - 1.0, TOLERANCES.grid_strict, ca.inf
                    else:
                        expr, lo, hi = ratio / cpar[gi] - 1.0, -ca.inf, -TOLERANCES.grid_strict
            if con.name == "bandwidth_eq":
                lo = hi = 0.0
            # judged on what does not involve the bound c, so that the verdict holds for every bound the
            # cached NLP is rebound to (a lifted bound, c ~ 1e20, makes ratio/c - 1 "constant" in floats)
            if self._is_constant(probe, y, bounds, params, p0):  # e.g. an add-on's H does not depend on alpha
                self.constant.append(con.name)
                continue
            if con.lo_hz == 0.0 and not con.point and not con.passivity_like and not con.integral:
                lim = terms.limit_at_zero(con)
                if lim is not None:
                    expr = ca.vertcat(expr, lim / cpar[gi] - 1.0)
            rows = self._rows.setdefault(con.name, [])
            nblk = len(terms.scen) if con.every_scenario and isinstance(terms, _SampledTerms) else 1
            size_c = self._slots[con.name][2] if con.name in self._slots else 0
            blocks = lambda r0: [r0 + j * size_c for j in range(nblk)]  # noqa: E731
            if elastic:
                # expr + s >= lo  /  expr - s <= hi  (both for an equality)
                if lo > -ca.inf:
                    rows += [(b, lo, ca.inf) for b in blocks(len(lbg))]
                    groups.append(expr + slack[gi]); lbg += [lo] * expr.shape[0]; ubg += [ca.inf] * expr.shape[0]
                if hi < ca.inf:
                    rows += [(b, -ca.inf, hi) for b in blocks(len(lbg))]
                    groups.append(expr - slack[gi]); lbg += [-ca.inf] * expr.shape[0]; ubg += [hi] * expr.shape[0]
            else:
                rows += [(b, lo, hi) for b in blocks(len(lbg))]
                groups.append(expr)
                lbg += [lo] * expr.shape[0]
                ubg += [hi] * expr.shape[0]
            self.group_names += [con.name] * expr.shape[0]
        col = terms.stability()
        groups.append(ca.vertcat(*col))
        lbg += [TOLERANCES.stability] * len(col)
        ubg += [ca.inf] * len(col)
        self.group_names += ["stability"] * len(col)

        f = terms.objective(np.asarray(r.objective_hz, float), r.objective_w)
        if r.spec.noise_weight > 0 and not elastic:  # the parts of formulation.objective_parts, on the same nodes
            for s, (sigma, ref) in r.noise_ref.items():
                f = f + wpar * terms.mean_asd2(s, sigma, r.penalty_hz, r.penalty_w) / ref
        params.append(wpar)
        p0.append(float(r.spec.noise_weight))
        if elastic:
            f = ca.sum1(slack)
            y = ca.vertcat(y, slack)
        self.elastic = elastic
        self.nx = int(y.shape[0])
        lb = [math.log(bounds[nm][0]) for nm in self.free]
        ub = [math.log(bounds[nm][1]) for nm in self.free]
        if elastic:
            lb += [0.0] * len(self.constraints)
            ub += [ca.inf] * len(self.constraints)
        self.lbx, self.ubx = np.array(lb), np.array(ub)
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
        for name, (_, used, size, _) in self._slots.items():  # spare slots start free
            for row0, _, _ in self._rows.get(name, []):
                self.lbg[row0 + used:row0 + size], self.ubg[row0 + used:row0 + size] = -np.inf, np.inf
        g = ca.vertcat(*groups)
        pv = ca.vertcat(*params) if params else ca.SX(0, 1)
        self.p = np.array(p0, float)
        self._omega0 = omega0
        self._terms = terms
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.tol": 1e-9,
            "ipopt.acceptable_tol": 1e-7,
            "ipopt.max_iter": 500,
            "ipopt.mu_strategy": "adaptive",
        }
        if isinstance(terms, _SampledTerms) and not elastic:
            # the sampled loop's exact Hessian costs more to build than its few iterations save
            opts["ipopt.hessian_approximation"] = "limited-memory"
        self.solver = ca.nlpsol("sea_tune", "ipopt", {"x": y, "f": f, "g": g, "p": pv}, opts)
        self.g_fun = ca.Function("g", [y, pv], [g])
        self.f_fun = ca.Function("f", [y, pv], [f])

    def _pack(self, r: Resolved, grids: Mapping[str, np.ndarray]) -> np.ndarray:
        """The parameter vector of ``r`` on ``grids``: the bounds, each banded constraint's slots, the noise weight."""
        p: list[float] = [float(con.c) for con in r.constraints]
        for con in r.constraints:
            if con.name in self._slots:
                p += list(_slot_data(self._terms, np.asarray(grids[con.name], float)).flatten(order="F"))
        p.append(float(r.spec.noise_weight))
        return np.array(p, float)

    def rebind(self, r: Resolved, grids: Mapping[str, np.ndarray]) -> TunerNLP:
        """This NLP for another resolved problem of the same structure (:func:`structure_key`): its own parameters."""
        out = copy.copy(self)
        out.p = self._pack(r, grids)
        out.constraints = list(r.constraints)
        return out

    def state(self) -> GridState:
        """A fresh copy of the grid parameters as built (each trajectory refines its own)."""
        return GridState(self.p.copy(), {k: v[1] for k, v in self._slots.items()}, self.lbg.copy(), self.ubg.copy())

    def add_points(self, state: GridState, name: str, hz: Sequence[float]) -> bool:
        """Add grid frequencies (Hz) to a banded constraint of ``state``; False when its spare slots are used up."""
        if name not in self._slots:
            return False
        off, _, size, width = self._slots[name]
        used = state.used[name]
        hz = list(hz)
        if used + len(hz) > size:
            return False
        block = state.p[off:off + size * width].reshape((size, width), order="F")
        block[used:used + len(hz)] = self._terms.point_data(np.asarray(hz, float))
        state.p[off:off + size * width] = block.flatten(order="F")
        for row0, lo, hi in self._rows.get(name, []):
            state.lbg[row0 + used:row0 + used + len(hz)], state.ubg[row0 + used:row0 + used + len(hz)] = lo, hi
        state.used[name] = used + len(hz)
        return True

    def _is_constant(self, expr: Any, y: Any, bounds: Mapping[str, tuple[float, float]], params: list[Any], p0: list[float]) -> bool:
        """True if ``expr`` does not vary over the box of the free gains.

        Symbolic dependence is not enough: an add-on's H depends on alpha in
        its algebra but not in value (the DOB's factors cancel).
        """
        import casadi as ca
        if not ca.depends_on(expr, y):
            return True
        pv = ca.vertcat(*params) if params else ca.SX(0, 1)
        f = ca.Function("probe", [y, pv], [expr])
        fun = lambda pt: f(pt, np.array(p0, float))  # noqa: E731
        lo = np.array([math.log(bounds[n][0]) for n in self.free])
        hi = np.array([math.log(bounds[n][1]) for n in self.free])
        pts = [lo + t * (hi - lo) for t in (0.1, 0.37, 0.61, 0.9)]
        vals = [np.asarray(fun(pt), float).ravel() for pt in pts]
        ref = vals[0]
        if not np.all(np.isfinite(ref)):
            return False
        # values that cancel in exact algebra still differ in the last bits after rounding
        return all(np.allclose(v, ref, rtol=1e-7, atol=1e-10) for v in vals[1:])

    def solve(self, x0: np.ndarray, lam_g0: np.ndarray | None = None, state: GridState | None = None) -> NLPSolution:
        """Solve from ``x0`` (log gains, and slacks for the elastic problem) on ``state``'s grids (default: as built)."""
        p, lbg, ubg = (self.p, self.lbg, self.ubg) if state is None else (state.p, state.lbg, state.ubg)
        args: dict[str, Any] = {"x0": x0, "lbx": self.lbx, "ubx": self.ubx, "lbg": lbg, "ubg": ubg, "p": p}
        if lam_g0 is not None and lam_g0.size == self.lbg.size:
            args["lam_g0"] = lam_g0
        try:
            out = self.solver(**args)
        except RuntimeError as exc:  # CasADi raises on evaluation errors
            return NLPSolution(Status.SOLVER_ERROR, f"exception: {exc}", np.asarray(x0, float), math.inf, 0)
        st = self.solver.stats()
        ret = str(st.get("return_status", "unknown"))
        status = IPOPT_STATUS.get(ret, Status.SOLVER_ERROR)
        return NLPSolution(
            status=status,
            return_status=ret,
            x=np.asarray(out["x"], float).ravel(),
            f=float(out["f"]),
            iterations=int(st.get("iter_count", 0)),
            lam_g=np.asarray(out["lam_g"], float).ravel(),
        )


def _slot_data(terms: _PolyTerms | _SampledTerms, g: np.ndarray) -> np.ndarray:
    """A banded constraint's parameter block: the data of its grid ``g`` (Hz) and of :data:`GRID_SLOTS` spare rows."""
    return terms.point_data(np.concatenate([g, np.full(GRID_SLOTS, g[0])]))


def _digest(x: Any) -> Any:
    """``x`` for :func:`structure_key`: arrays by their bytes (their repr elides), containers item by item."""
    if isinstance(x, np.ndarray):
        return ("array", x.dtype.str, x.shape, hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest())
    if isinstance(x, Mapping):
        return tuple((k, _digest(v)) for k, v in sorted(x.items(), key=lambda kv: str(kv[0])))
    if isinstance(x, (list, tuple)):
        return tuple(_digest(v) for v in x)
    return repr(x)


def structure_key(r: Resolved, grids: Mapping[str, np.ndarray], elastic: bool) -> str:
    """What the NLP's graph depends on: everything in ``r`` but the constraints' bounds, the noise weight and the starts.

    Two resolved problems with the same key have the same NLP up to its
    parameters (:meth:`TunerNLP.rebind`): a front's points differ only in
    the swept bound.
    """
    cons = [(c.name, c.a, c.b, c.sense, c.lo_hz, c.hi_hz, c.passivity_like, c.extra_a, c.extra_b, c.every_scenario, c.integral)
            for c in r.constraints]
    parts = (elastic, type(r.controller).__module__, type(r.controller).__qualname__, r.controller.name, repr(r.problem), [repr(sc.problem) for sc in r.scenarios], r.free, r.fixed, r.bounds,
             r.omega0, repr(r.reference_gains), repr(r.tracking_gains), cons, {k: np.asarray(g).size for k, g in grids.items()},
             r.objective_hz, r.objective_w, r.spec.noise_weight > 0, r.penalty_hz, r.penalty_w, r.noise_ref, r.rms_hz, r.rms_w)
    return hashlib.sha256(repr(_digest(parts)).encode()).hexdigest()


#: NLPs kept per thread, most recently used last (a front's points share one)
NLP_CACHE_SIZE = 8
#: one cache per thread id, held by the module (not thread-local storage: CasADi objects destroyed in a
#: thread's teardown crashed the interpreter at exit); a finished thread's id, when reused, reuses its cache
_CACHES: dict[int, OrderedDict[str, TunerNLP]] = {}
_CACHES_LOCK = threading.Lock()


def nlp_cache() -> OrderedDict[str, TunerNLP]:
    """This thread's NLP cache: a CasADi solver and its statistics are one call's at a time, and a Dask
    worker runs tasks in threads, so no two running threads share one."""
    with _CACHES_LOCK:
        return _CACHES.setdefault(threading.get_ident(), OrderedDict())


def build_nlp(r: Resolved, grids: Mapping[str, np.ndarray], *, elastic: bool = False) -> TunerNLP:
    """The NLP of a resolved problem on ``grids`` (the elastic one to explain infeasibility).

    Built once per :func:`structure_key` and thread; a later problem of the
    same structure gets the cached NLP rebound to its own parameters (the
    same graph and arithmetic as a fresh build, and a "constant" verdict that
    does not involve the bounds, so results do not depend on what ran before
    in the process).
    """
    key = structure_key(r, grids, elastic)
    cache = nlp_cache()
    hit = cache.get(key)
    if hit is not None:
        cache.move_to_end(key)
        return hit.rebind(r, grids)
    nlp = TunerNLP(r, grids, elastic=elastic)
    cache[key] = nlp
    while len(cache) > NLP_CACHE_SIZE:
        cache.popitem(last=False)
    return nlp


class _PolyTerms:
    """The ideal loop's terms: polynomials in ``xhat = (w/w0)^2``, evaluated at grid parameters."""

    def __init__(self, r: Resolved, flat: Mapping[str, Any]) -> None:
        plant, ctrl = r.problem.plant, r.controller
        law = ctrl.law(plant, ctrl.nest(flat))
        self.cl = closed_loop_polys(law, plant.inertia, plant.damping, plant.stiffness)
        self.xp = x_polys(self.cl, ctrl.sensors)
        self.omega0 = r.omega0
        s0 = r.omega0 * r.omega0
        self.scale = lambda p: [c * s0**i for i, c in enumerate(p)]  # noqa: E731  x = s0 * xhat
        self.xps = {k: self.scale(p) for k, p in self.xp.items()}

    def xhat(self, hz: Any) -> np.ndarray:
        return ((TWO_PI * np.asarray(hz, float)) / self.omega0) ** 2

    def point_data(self, hz: np.ndarray) -> np.ndarray:
        """Each frequency's data as a row: ``xhat = (w/w0)^2``."""
        return self.xhat(hz)[:, None]

    def at(self, con: Constraint, xh: Any) -> tuple[Any, Any, Any]:
        a, b = (self.scale(p) for p in con.polys(self.xp, as_float=True))
        return peval(a, xh), peval(b, xh), peval(self.xps["zn2"], xh)

    def limit_at_zero(self, con: Constraint) -> Any | None:
        """The limit w -> 0 from the first structurally non-zero coefficients (a grid point near 0 loses it to rounding)."""
        a, b = (self.scale(p) for p in con.polys(self.xp, as_float=True))
        return _limit_at_zero(a, b)

    def stability(self) -> list[Any]:
        """Routh column of the monic, frequency-normalised characteristic polynomial."""
        char = [c * self.omega0**i for i, c in enumerate(self.cl.char)]
        monic = [c / char[-1] for c in char]
        return routh_column(monic)[1:]

    def objective(self, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of 20 log10 |Z| at ``hz`` (weights ``wt``)."""
        import casadi as ca

        xo = ca.DM(self.xhat(hz))
        return ca.dot(ca.DM(wt), 10.0 * ca.log10(peval(self.xps["zn2"], xo) / peval(self.xps["zd2"], xo)))

    def mean_asd2(self, sensor: str, sigma: float, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of a sensor's noise PSD at ``hz``."""
        import casadi as ca

        xg = ca.DM(self.xhat(hz))
        return ca.dot(ca.DM(wt), peval(self.xps[f"t2_{sensor}"], xg) / peval(self.xps["zd2"], xg) * sigma * sigma)


class _CPair:
    """A complex value (or vector) as a pair of real CasADi expressions: CasADi has no complex numbers."""

    __slots__ = ("re", "im")

    def __init__(self, re: Any, im: Any) -> None:
        self.re, self.im = re, im

    @staticmethod
    def of(x: Any) -> _CPair:
        if isinstance(x, _CPair):
            return x
        import casadi as ca

        arr = np.asarray(x)
        if np.iscomplexobj(arr):
            return _CPair(ca.DM(arr.real), ca.DM(arr.imag))
        if isinstance(x, (int, float, np.floating, np.integer)) or arr.dtype.kind in "fi":
            return _CPair(x if arr.ndim == 0 else ca.DM(arr), 0.0)
        return _CPair(x, 0.0)  # a real symbol

    def __add__(self, o: Any) -> _CPair:
        o = _CPair.of(o)
        return _CPair(self.re + o.re, self.im + o.im)

    __radd__ = __add__

    def __neg__(self) -> _CPair:
        return _CPair(-self.re, -self.im)

    def __sub__(self, o: Any) -> _CPair:
        return self + (-_CPair.of(o))

    def __rsub__(self, o: Any) -> _CPair:
        return _CPair.of(o) - self

    def __mul__(self, o: Any) -> _CPair:
        o = _CPair.of(o)
        return _CPair(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    __rmul__ = __mul__

    def conj(self) -> _CPair:
        return _CPair(self.re, -self.im)


class _SampledTerms:
    """The sampled loop's terms: its fractions at numeric grid frequencies, with symbolic controller coefficients.

    Every polynomial is written in ``w = z - 1`` (the same delta basis as
    the analysis), and its values at all grid points are one product of a
    numeric Vandermonde matrix with the symbolic coefficient vector.
    """

    def __init__(self, r: Resolved, flat: Mapping[str, Any]) -> None:
        ctrl = r.controller
        g = ctrl.nest(flat)
        self.r = r
        self.sensors = ctrl.sensors
        self.scen = []
        for sc in r.scenarios:
            p = sc.problem
            impl = p.implementation
            ops = SampledOps(impl, delta=True)  # built in w = z - 1: no cancellation near z = 1
            law = DiscreteLaw.from_paths(ctrl.blocks(p.plant, g, ops), ops.T, impl.delay_samples)
            a, nd, nq = zoh_plant_delta(p.plant, impl.period_s)
            polys = {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}
            self.scen.append((p, law, polys, (a, nd, nq)))
        self._ref = SampledLoop(ctrl, r.problem, r.tracking_gains or r.reference_gains)
        self.period = r.problem.implementation.period_s
        self.deg = max(len(v) for _, _, polys, _ in self.scen for v in polys.values())

    @property
    def _width(self) -> int:
        return 3 + 2 * self.deg + 2 * len(self.scen) + 4

    def point_data(self, hz: np.ndarray) -> np.ndarray:
        """Each frequency's data as a row: w, the hold, the powers of z - 1, z^n per scenario, the reference's H.

        Numeric for fixed grid points, or stored in NLP parameters (grid slots):
        everything that depends on the frequency but not on the gains.
        """
        w = TWO_PI * np.asarray(hz, float)
        th = w * self.period
        zm1 = -2 * np.sin(th / 2) ** 2 + 1j * np.sin(th)
        hold = _hold(th)
        cols = [w, hold.real, hold.imag]
        powers = np.stack([zm1**k for k in range(self.deg)], axis=1)
        cols += [powers.real[:, k] for k in range(self.deg)] + [powers.imag[:, k] for k in range(self.deg)]
        for _, law, _, _ in self.scen:
            zn = np.exp(1j * th * law.delay_samples)
            cols += [zn.real, zn.imag]
        rn, rd = self._ref.fractions(w)["H"]
        cols += [rn.real, rn.imag, rd.real, rd.imag]
        return np.stack(cols, axis=1)

    def _fractions(self, idx: int, X: Any, keys: Sequence[str]) -> dict[str, tuple[_CPair, _CPair]]:
        import casadi as ca

        p, law, polys, _ = self.scen[idx]
        d = self.deg
        vr, vi = X[:, 3:3 + d], X[:, 3 + d:3 + 2 * d]

        def ev(name: str) -> _CPair:
            cs = polys[name]
            vec = ca.vertcat(*[ca.SX(c) if not isinstance(c, ca.SX) else c for c in cs])
            n = len(cs)
            return _CPair(ca.mtimes(vr[:, :n], vec), ca.mtimes(vi[:, :n], vec))

        hold = _CPair(X[:, 1], X[:, 2])
        c0 = 3 + 2 * d + 2 * idx
        zn = _CPair(X[:, c0], X[:, c0 + 1])
        s = _CPair(0.0, X[:, 0])
        sensors = [k[2:] for k in keys if k.startswith("T:")]
        outs = [k for k in keys if not k.startswith("T:")]
        return loop_fractions(ev, s, hold, zn, p.plant, sensors, outs)

    def _quantities(self, idx: int, X: Any, tracking: bool) -> dict[str, Any]:
        import casadi as ca

        keys = ("H", "Z", *[f"T:{s}" for s in self.sensors])
        fr = self._fractions(idx, X, keys)
        dc = self._fractions(idx, ca.DM(self.point_data(np.zeros(1))), ("H",))["H"]
        ref = None
        if tracking:
            c0 = 3 + 2 * self.deg + 2 * len(self.scen)
            ref = {"H": (_CPair(X[:, c0], X[:, c0 + 1]), _CPair(X[:, c0 + 2], X[:, c0 + 3]))}
        return sampled_quantities(fr, (dc[0].re, dc[1].re), _CPair.conj, ref)

    def at(self, con: Constraint, X: Any) -> tuple[Any, Any, Any]:
        import casadi as ca

        idx = range(len(self.scen)) if con.every_scenario else [0]
        out: tuple[list[Any], list[Any], list[Any]] = ([], [], [])
        for i in idx:
            q = self._quantities(i, X, isinstance(con.extra_a, str))
            a, b = con.quantities(q)
            for lst, v in zip(out, (a.re, b.re, q["zn2"].re)):
                lst.append(v)
        return tuple(ca.vertcat(*lst) for lst in out)  # type: ignore[return-value]

    def limit_at_zero(self, con: Constraint) -> Any | None:
        """The ratio just above w = 0 (1e-6 of the target bandwidth), where a quantity of the band may vanish.

        The fractions are entire and well conditioned there, so the ratio of two
        quantities that both vanish at DC (the tracking error of a loop with
        exact integral action) is its limit to about 1e-9.
        """
        import casadi as ca

        a, b, _ = self.at(con, ca.DM(self.point_data(np.array([1e-6 * self.r.omega0 / TWO_PI]))))
        return ca.vertcat(a / b)

    def stability(self) -> list[Any]:
        """Routh columns of the Cayley-mapped characteristic polynomials, in every scenario, scaled and monic.

        The Cayley map sends the closed-loop poles near ``z = 1`` to ``w ~ sT/2``: the
        polynomial in w is rescaled by ``w0 = omega0 T / 2`` so that its roots are O(1)
        and the Routh entries of a stable loop are not vanishingly small.
        """
        out: list[Any] = []
        for p, law, _, (a, nd, nq) in self.scen:
            k = p.plant.stiffness
            zn = delta_power(law.delay_samples)
            char = padd(pmul(pmul(a, law.den), zn), padd(pscale(pmul(nd, law.nums["t"]), k), pmul(nq, law.nums["q"])))
            w0 = self.r.omega0 * p.implementation.period_s / 2
            w = [c * w0**i for i, c in enumerate(cayley_delta(char))]
            monic = [c / w[-1] for c in w]
            out += routh_column(monic)[1:]
        return out

    def objective(self, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of 20 log10 |Z| at ``hz`` (weights ``wt``)."""
        import casadi as ca

        q = self._quantities(0, ca.DM(self.point_data(hz)), False)
        return ca.dot(ca.DM(wt), 10.0 * ca.log10(q["zn2"].re / q["zd2"].re))

    def mean_asd2(self, sensor: str, sigma: float, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of a sensor's noise PSD at ``hz``."""
        import casadi as ca

        q = self._quantities(0, ca.DM(self.point_data(hz)), False)
        return ca.dot(ca.DM(wt), q[f"t2_{sensor}"].re / q["td2"].re * sigma * sigma)


#: two local optima closer than this in every log-gain are one (IPOPT's tolerance is far below it)
SAME_OPTIMUM = 1e-5


@dataclass
class _Trajectory:
    nlp: TunerNLP
    state: GridState
    x0: np.ndarray
    x: np.ndarray
    lam: np.ndarray | None
    f: float
    starts: list[int]


class _IpoptSession(Session):
    """Every start solved on the initial grid; each distinct local optimum then refines its own grid, warm-started."""

    def __init__(self, r: Resolved, start: Mapping[str, float] | None) -> None:
        self.r = r
        self.starts = start_points(r, r.spec.multistart)
        if r.start_part is not None:
            k, m = r.start_part
            self.starts = self.starts[k::m]
        self.trajs: list[_Trajectory] = []
        self.info = {"method": "nlp (CasADi + IPOPT)", "starts": len(self.starts), "iterations": 0, "constant": []}

    def _failure(self, sols: Sequence[NLPSolution], rinfo: dict[str, Any], constant: Sequence[str]) -> BackendResult:
        raw = tuple(s.return_status for s in sols)
        statuses = {s.status for s in sols}
        if Status.INFEASIBLE in statuses:
            status, msg = Status.INFEASIBLE, "IPOPT reported the gridded problem infeasible from every start."
        elif Status.ITERATION_LIMIT in statuses:
            status, msg = Status.ITERATION_LIMIT, "IPOPT reached its iteration limit from every start; try more tune.multistart or looser bounds."
        else:
            status, msg = Status.SOLVER_ERROR, f"IPOPT failed from every start ({', '.join(raw)}); try another tune.seed or tune.method."
        return BackendResult(status, (), raw, tuple(constant), msg, rinfo)

    def start(self, grids: Mapping[str, np.ndarray]) -> BackendResult:
        tb = time.perf_counter()
        # a warm start's cuts fill spare slots of the NLP on the plain grids (one cached NLP for a sweep)
        plain = initial_grids(self.r, warm=False)
        extra = {n: np.setdiff1d(g, plain[n]) for n, g in grids.items()}
        fits = all(e.size <= GRID_SLOTS // 2 for e in extra.values())
        nlp = build_nlp(self.r, plain if fits else grids)
        build = time.perf_counter() - tb
        base = nlp.state()
        if fits:
            for n, e in extra.items():
                if e.size:
                    nlp.add_points(base, n, e)
        sols = [nlp.solve(x0, None, base) for x0 in self.starts]
        sols = self._restore(grids, nlp, base, sols)
        self.info["iterations"] += sum(s.iterations for s in sols)
        self.info["constant"] = nlp.constant
        self.info["converged"] = sum(s.status == Status.OPTIMAL for s in sols)
        raw = tuple(s.return_status for s in sols)
        rinfo = {"grid_points": int(sum(g.size for g in grids.values())), "build_s": build, "return_status": list(raw)}
        order = sorted((i for i, s in enumerate(sols) if s.status == Status.OPTIMAL), key=lambda i: (sols[i].f, i))
        if not order:
            return self._failure(sols, rinfo, nlp.constant)
        for i in order:  # distinct optima only: starts that reach the same point share one trajectory
            same = next((t for t in self.trajs if np.max(np.abs(t.x - sols[i].x)) < SAME_OPTIMUM), None)
            if same is not None:
                same.starts.append(i)
                continue
            self.trajs.append(_Trajectory(nlp, base.copy(), self.starts[i], sols[i].x, sols[i].lam_g, sols[i].f, [i]))
        self.info["distinct_optima"] = len(self.trajs)
        rinfo["grid_objectives"] = [t.f for t in self.trajs]
        cands = tuple(values_from_log(self.r, t.x) for t in self.trajs)
        return BackendResult(Status.OPTIMAL, cands, raw, tuple(nlp.constant), "", rinfo)

    def _restore(self, grids: Mapping[str, np.ndarray], nlp: TunerNLP, base: GridState,
                 sols: list[NLPSolution]) -> list[NLPSolution]:
        """Starts where IPOPT declared local infeasibility: find a feasible point first (phase 1), then re-solve.

        IPOPT's own restoration stalls from a start that violates passivity
        (the ideal cascaded PID's Table 2 gains, most random starts): it
        declared 19 of 20 single-start runs infeasible. The elastic problem
        (minimum total violation) from the same start finds a feasible point;
        the real problem from there converges. Built once, only when needed.
        """
        bad = [i for i, sl in enumerate(sols) if sl.status == Status.INFEASIBLE]
        if not bad:
            return sols
        el = build_nlp(self.r, grids, elastic=True)
        n = len(self.r.free)
        restored = 0
        phase1: list[NLPSolution] = []
        self.r.artefacts["ipopt.phase1"] = (el, phase1)  # the diagnosis reuses them if every start fails
        for i in bad:
            ph1 = el.solve(np.concatenate([self.starts[i], np.ones(len(self.r.constraints))]))
            self.info["iterations"] += ph1.iterations
            phase1.append(ph1)
            if ph1.status != Status.OPTIMAL or ph1.f > PHASE1_FEASIBLE:
                continue
            again = nlp.solve(ph1.x[:n], None, base)
            if again.status == Status.OPTIMAL:
                sols[i] = again
                restored += 1
        self.info["restored"] = self.info.get("restored", 0) + restored
        return sols

    def round(self, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        return self.start(grids) if not self.trajs else self.refine(0, grids, refined)

    def refine(self, k: int, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        t = self.trajs[k]
        build = 0.0
        if not all(t.nlp.add_points(t.state, c.name, c.violations) for c in refined):
            tb = time.perf_counter()  # out of spare slots: this trajectory gets its own NLP on its grown grid
            t.nlp = build_nlp(self.r, grids)
            t.state, t.lam = t.nlp.state(), None
            build = time.perf_counter() - tb
        sols = [t.nlp.solve(t.x, t.lam, t.state)]
        if sols[0].status != Status.OPTIMAL:
            # the warm start sits just outside the cut region and IPOPT can fail from there: go cold,
            # from this trajectory's own start first
            others = [x for x in self.starts if x is not t.x0]
            for x0 in [t.x0, *others]:
                sols.append(t.nlp.solve(x0, None, t.state))
                if sols[-1].status == Status.OPTIMAL:
                    break
        self.info["iterations"] += sum(s.iterations for s in sols)
        raw = tuple(s.return_status for s in sols)
        rinfo = {"trajectory": k, "grid_points": int(sum(g.size for g in grids.values())), "build_s": build, "return_status": list(raw)}
        ok = sorted((s for s in sols if s.status == Status.OPTIMAL), key=lambda s: s.f)
        if not ok:
            return self._failure(sols, rinfo, t.nlp.constant)
        t.x, t.lam, t.f = ok[0].x, ok[0].lam_g, ok[0].f
        rinfo["grid_objective"] = t.f
        return BackendResult(Status.OPTIMAL, (values_from_log(self.r, t.x),), raw, tuple(t.nlp.constant), "", rinfo)


class IpoptNLP(Backend):
    """CasADi + IPOPT on the gridded problem in log-gains, for any free gains."""

    name = "ipopt"
    method = "nlp"
    accepts = "any"
    STATUS_MAP = IPOPT_STATUS

    def applies(self, r: Resolved) -> bool:
        return True

    def session(self, r: Resolved, start: Mapping[str, float] | None = None) -> Session:
        return _IpoptSession(r, start)

    def diagnose(self, r: Resolved) -> tuple[Status, str] | None:
        """Explain infeasibility: minimise the total violation with one slack per constraint."""
        best = None
        cached = r.artefacts.get("ipopt.phase1")
        if cached is not None and r.start_part is None and len(cached[1]) == len(start_points(r, r.spec.multistart)):
            # the session's phase-1 solves, from every one of its starts on the same grid
            el, sols = cached
            best = min((s for s in sols if s.status == Status.OPTIMAL), key=lambda s: s.f, default=None)
        if best is None:
            el = build_nlp(r, initial_grids(r), elastic=True)
            for xg in start_points(r, max(2, r.spec.multistart)):
                sol = el.solve(np.concatenate([xg, np.ones(len(r.constraints))]))
                if sol.status == Status.OPTIMAL and (best is None or sol.f < best.f):
                    best = sol
        if best is None:
            return Status.SOLVER_ERROR, "IPOPT reported the problem infeasible, and the diagnosis failed too; try another tune.seed."
        slack = best.x[len(r.free):]
        if best.f <= PHASE1_FEASIBLE:
            return Status.SOLVER_ERROR, "IPOPT reported infeasibility, but a feasible grid point exists; try another tune.seed or more tune.multistart."
        by_name = {c.name: c for c in r.constraints}
        groups: dict[str, float] = {}
        for c, s in zip(r.constraints, slack):
            key = "bandwidth" if c.name.startswith("bandwidth") else c.name
            groups[key] = max(groups.get(key, 0.0), float(s))
        worst = [k for k, s in sorted(groups.items(), key=lambda kv: -kv[1]) if s > 1e-5]
        # what the least-violating design actually achieves, in the units of each target
        try:
            g = gains_at(r, values_from_log(r, best.x[: len(r.free)]))
            rep = summarize(closed_loop(r.controller, r.problem, g), r.problem)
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
        msg += (" Relax one of them: move tune.bandwidth_hz, or raise tune.noise_asd_max, tune.resonance_peak_db, "
                "tune.noise_rms_max or tune.tracking_error_max, or free more gains.")
        return Status.INFEASIBLE, msg
def _achieved(name: str, rep: LoopSummary | None, slack: float) -> str:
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
        if name == "noise_rms":
            return f"the closest design has {total_noise_rms(rep.noise_rms):.4g} N m RMS"
        if name == "passivity":
            return f"the closest design has min Re Z = {rep.min_re_z:.3g} N m s/rad at {rep.min_re_z_hz:.3g} Hz"
    return f"missed by {100 * slack:.3g} % of the bound"
