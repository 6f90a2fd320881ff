"""The NLP of one resolved problem on its grids, built with CasADi: one small function per kind of row.

The control law is evaluated on CasADi symbols through the same code that
builds numeric closed loops (:mod:`sea_tune.model.controllers`), and every
constraint of :mod:`sea_tune.tuning.constraints` is sampled on its frequency
grid. For a well-scaled problem:

* the decision variables are the logarithms of the free gains;
* frequencies are normalised by the target bandwidth (``x = (w/w0)^2``);
* every constraint is a dimensionless ratio, normalised by its bound
  (``ratio/c - 1``), or ``cos(phase Z)`` for passivity;
* stability is Routh's first column of the frequency-normalised monic
  characteristic polynomial.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ....status import Status
from ...constraints import Constraint, ConstraintKind
from ...formulation import Resolved, by_model, max_nodes
from ...tolerances import TOLERANCES
from .sampled_terms import SampledTerms
from .settings import DEFAULT_SETTINGS, IpoptSettings
from .step_terms import step_row
from .terms import PolyTerms, Terms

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


def terms_for(r: Resolved, flat: Mapping[str, Any]) -> Terms:
    """The terms of ``r``'s model on the gains ``flat`` (symbols for the free ones)."""
    return by_model(r, PolyTerms, SampledTerms)(r, flat)


@dataclass
class _Rows:
    """The NLP as it is built: parameters and their values, constraint rows and their bounds, slot bookkeeping."""

    cpar: Any  # every constraint's bound c
    slack: Any  # the elastic problem's slack per constraint, or None
    params: list[Any]
    p0: list[float]
    groups: list[Any] = field(default_factory=list)
    group_names: list[str] = field(default_factory=list)
    lbg: list[float] = field(default_factory=list)
    ubg: list[float] = field(default_factory=list)
    #: name -> (offset, used, size, width) of a banded constraint's grid slots in the parameters
    slots: dict[str, tuple[int, int, int, int]] = field(default_factory=dict)
    #: name -> (first row, lower, upper) of each block of `size` rows: one block per scenario the
    #: constraint is evaluated in, and per side of the elastic problem's equality
    rows: dict[str, list[tuple[int, float, float]]] = field(default_factory=dict)
    constant: list[str] = field(default_factory=list)


def _values(gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows) -> tuple[Any, Any, Any]:
    """``(a, b, |Z|^2)`` of a frequency constraint: at its one point, or at parameters of its grid slots.

    Banded constraints sample at parameters (each point's data: x = (w/w0)^2
    for the ideal loop, the powers of z - 1, the hold and the delay for the
    sampled one), so that grid cuts fill spare slots instead of rebuilding the solver.
    """
    import casadi as ca

    if con.point:
        return terms.at(con, ca.DM(terms.point_data(np.array([con.lo_hz]))))
    g = np.asarray(grids[con.name], float)
    data = _slot_data(terms, g)
    size, width = data.shape
    xh = ca.SX.sym(f"x_{gi}", size, width)
    acc.slots[con.name] = (len(acc.p0), g.size, size, width)
    acc.params.append(ca.vec(xh))
    acc.p0 += list(data.flatten(order="F"))  # ca.vec stacks columns
    return terms.at(con, xh)


#: a row's expression, its bounds, and the probe its "constant" verdict is judged on
Row = tuple[Any, float, float, Any]


def _integral_row(gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows, r: Resolved) -> Row:
    """noise_rms: one row, the total noise PSD on fixed quadrature nodes."""
    import casadi as ca

    sig = {sn: r.problem.sensors.sigma(sn) for sn in r.controller.sensors}
    total = sum(terms.mean_asd2(sn, sig[sn], r.rms_hz, r.rms_w) for sn in r.controller.sensors)
    return total / acc.cpar[gi] - 1.0, -ca.inf, -TOLERANCES.quadrature, total


def _passivity_row(gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows, r: Resolved) -> Row:
    """Re Z (less the margin) over |Z|: cos(phase Z), defined where the bound c is 0."""
    import casadi as ca

    a, b, zn2 = _values(gi, con, terms, grids, acc)
    probe = ca.vertcat(a / ca.sqrt(zn2 * b), ca.sqrt(b / zn2))  # expr = first - c second
    return (a - acc.cpar[gi] * b) / ca.sqrt(zn2 * b), TOLERANCES.grid_strict, ca.inf, probe


def _ratio_row(gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows, r: Resolved) -> Row:
    """A ratio against its bound, ``a/(c b) - 1``, kept strictly on its side."""
    import casadi as ca

    a, b, _ = _values(gi, con, terms, grids, acc)
    ratio = a / b
    if con.sense == ">=":
        return ratio / acc.cpar[gi] - 1.0, TOLERANCES.grid_strict, ca.inf, ratio
    return ratio / acc.cpar[gi] - 1.0, -ca.inf, -TOLERANCES.grid_strict, ratio


def _equality_row(gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows, r: Resolved) -> Row:
    """The bandwidth at a single target: the ratio row, held at 0."""
    expr, _, _, probe = _ratio_row(gi, con, terms, grids, acc, r)
    return expr, 0.0, 0.0, probe


#: each constraint kind's row
ROW_BUILDERS: dict[ConstraintKind, Callable[..., Row]] = {
    ConstraintKind.BANDWIDTH_EQ: _equality_row,
    ConstraintKind.BANDWIDTH_LOW: _ratio_row,
    ConstraintKind.BANDWIDTH_HIGH: _ratio_row,
    ConstraintKind.RESONANCE_PEAK: _ratio_row,
    ConstraintKind.NOISE: _ratio_row,
    ConstraintKind.NOISE_RMS: _integral_row,
    ConstraintKind.TRACKING: _ratio_row,
    ConstraintKind.IMPEDANCE_EXCESS: _ratio_row,
    ConstraintKind.PASSIVITY: _passivity_row,
    ConstraintKind.PASSIVITY_MARGIN: _passivity_row,
    ConstraintKind.STEP_OVERSHOOT: step_row,  # on a time grid, built into the graph (a cut rebuilds the NLP)
    ConstraintKind.STEP_SETTLING: step_row,
    ConstraintKind.STEP_RISE: step_row,
}


def _append_rows(gi: int, con: Constraint, expr: Any, lo: float, hi: float, nblk: int, acc: _Rows, elastic: bool) -> None:
    """Add ``con``'s rows (both sides of an equality, each with its slack, in the elastic problem)."""
    import casadi as ca

    rows = acc.rows.setdefault(con.name, [])
    size_c = acc.slots[con.name][2] if con.name in acc.slots else 0
    blocks = lambda r0: [r0 + j * size_c for j in range(nblk)]  # noqa: E731
    n = expr.shape[0]
    if elastic:
        # expr + s >= lo  /  expr - s <= hi  (both for an equality)
        if lo > -ca.inf:
            rows += [(b, lo, ca.inf) for b in blocks(len(acc.lbg))]
            acc.groups.append(expr + acc.slack[gi]); acc.lbg += [lo] * n; acc.ubg += [ca.inf] * n
        if hi < ca.inf:
            rows += [(b, -ca.inf, hi) for b in blocks(len(acc.lbg))]
            acc.groups.append(expr - acc.slack[gi]); acc.lbg += [-ca.inf] * n; acc.ubg += [hi] * n
    else:
        rows += [(b, lo, hi) for b in blocks(len(acc.lbg))]
        acc.groups.append(expr)
        acc.lbg += [lo] * n
        acc.ubg += [hi] * n
    acc.group_names += [con.name] * n


class TunerNLP:
    """The NLP of one resolved problem on its grids; solve it from several starts.

    Parameters
    ----------
    r : Resolved
        The problem, on its model (the terms of :func:`terms_for`).
    grids : dict
        ``{constraint name: frequencies in Hz}`` for the banded constraints.
    elastic : bool
        Build the elastic (phase-1) problem instead: one slack per constraint
        group, minimising their sum; used to explain infeasibility.
    settings : IpoptSettings
        IPOPT's options.
    """

    def __init__(self, r: Resolved, grids: Mapping[str, np.ndarray], *, elastic: bool = False,
                 settings: IpoptSettings = DEFAULT_SETTINGS) -> None:
        import casadi as ca  # loaded by the backend that uses it, not by `import sea_tune`

        self.free = list(r.free)
        self.constraints = list(r.constraints)
        self.elastic = elastic
        y = ca.SX.sym("logk", len(self.free))
        flat: dict[str, Any] = dict(r.fixed)
        for i, name in enumerate(self.free):
            flat[name] = ca.exp(y[i])
        terms = terms_for(r, flat)
        # every constraint's bound c, and the noise weight, are parameters too: one NLP serves a sweep of
        # budgets (the NLPCache), with the same floating-point graph as a fresh build
        cpar = ca.SX.sym("c", len(self.constraints))
        wpar = ca.SX.sym("noise_weight")
        slack = ca.SX.sym("slack", len(self.constraints)) if elastic else None
        acc = _Rows(cpar, slack, [cpar], [float(con.c) for con in self.constraints])
        for gi, con in enumerate(self.constraints):
            self._add_constraint(gi, con, terms, grids, acc, r, y)
        col = terms.stability()
        acc.groups.append(ca.vertcat(*col))
        acc.lbg += [TOLERANCES.stability] * len(col)
        acc.ubg += [ca.inf] * len(col)
        acc.group_names += ["stability"] * len(col)
        #: with tune.objective = "max_db" (not in the elastic problem), the epigraph variable t after the log gains
        self.epigraph = r.spec.objective == "max_db" and not elastic
        self._worst_db = None
        if self.epigraph:
            t = ca.SX.sym("t_db")
            imp = self._epigraph(r, terms, t, y, acc)
            y = ca.vertcat(y, t)
        else:
            imp = terms.objective(np.asarray(r.objective_hz, float), r.objective_w)
        f = self._objective(r, terms, imp, wpar, acc)
        if elastic:
            f = ca.sum1(slack)
            y = ca.vertcat(y, slack)
        self._finish_bounds(r, acc)
        self.group_names, self.constant = acc.group_names, acc.constant
        self._slots, self._rows = acc.slots, acc.rows
        g = ca.vertcat(*acc.groups)
        pv = ca.vertcat(*acc.params) if acc.params else ca.SX(0, 1)
        self.p = np.array(acc.p0, float)
        self._omega0 = r.omega0
        self._terms = terms
        opts = settings.options(cheap_hessian=not terms.exact_hessian and not elastic)
        self.solver = ca.nlpsol("sea_tune", "ipopt", {"x": y, "f": f, "g": g, "p": pv}, opts)

    def _add_constraint(self, gi: int, con: Constraint, terms: Terms, grids: Mapping[str, np.ndarray], acc: _Rows,
                        r: Resolved, y: Any) -> None:
        """``con``'s rows, unless the free gains cannot move it; with its limit at w -> 0 where its band starts there."""
        import casadi as ca

        expr, lo, hi, probe = ROW_BUILDERS[con.kind](gi, con, terms, grids, acc, r)
        # judged on what does not involve the bound c, so that the verdict holds for every bound the
        # cached NLP is rebound to (a lifted bound, c ~ 1e20, makes ratio/c - 1 "constant" in floats)
        if self._is_constant(probe, y, r.bounds, acc.params, acc.p0):  # e.g. an add-on's H does not depend on alpha
            acc.constant.append(con.name)
            return
        if con.lo_hz == 0.0 and not con.point and not con.passivity_like and not con.integral:
            lim = terms.limit_at_zero(con)
            if lim is not None:
                expr = ca.vertcat(expr, lim / acc.cpar[gi] - 1.0)
        _append_rows(gi, con, expr, lo, hi, terms.blocks(con), acc, self.elastic)

    def _objective(self, r: Resolved, terms: Terms, f: Any, wpar: Any, acc: _Rows) -> Any:
        """The impedance part ``f`` (the mean log |Z|, or the epigraph's t) and, with a noise weight, its penalty
        (the parts of formulation.objective_parts, on the same nodes)."""
        if r.spec.noise_weight > 0 and not self.elastic:
            for s, (sigma, ref) in r.noise_ref.items():
                f = f + wpar * terms.mean_asd2(s, sigma, r.penalty_hz, r.penalty_w) / ref
        acc.params.append(wpar)
        acc.p0.append(float(r.spec.noise_weight))
        return f

    def _epigraph(self, r: Resolved, terms: Terms, t: Any, y: Any, acc: _Rows) -> Any:
        """``tune.objective = "max_db"``: minimise ``t`` subject to 20 log10 |Z| <= t on the max's nodes; returns ``t``.

        The worst |Z| is not smooth in the gains; the epigraph form is (one
        variable more, one row per node). ``t`` starts at the worst value at
        the start point (:meth:`solve`), which meets every one of its rows.
        """
        import casadi as ca

        db = terms.impedance_db(max_nodes(r))
        acc.groups.append(db - t)
        acc.lbg += [-ca.inf] * db.shape[0]
        acc.ubg += [0.0] * db.shape[0]
        acc.group_names += ["objective_max"] * db.shape[0]
        self._worst_db = ca.Function("worst_db", [y], [ca.mmax(db)])
        return t

    def _finish_bounds(self, r: Resolved, acc: _Rows) -> None:
        """The variables' box (log gains, and slacks >= 0) and the rows' bounds, spare slots free."""
        import casadi as ca

        lb = [math.log(r.bounds[nm][0]) for nm in self.free]
        ub = [math.log(r.bounds[nm][1]) for nm in self.free]
        if self.epigraph:
            lb.append(-ca.inf)
            ub.append(ca.inf)
        if self.elastic:
            lb += [0.0] * len(self.constraints)
            ub += [ca.inf] * len(self.constraints)
        self.nx = len(lb)
        self.lbx, self.ubx = np.array(lb), np.array(ub)
        self.lbg, self.ubg = np.array(acc.lbg, float), np.array(acc.ubg, float)
        for name, (_, used, size, _) in acc.slots.items():  # spare slots start free
            for row0, _, _ in acc.rows.get(name, []):
                self.lbg[row0 + used:row0 + size], self.ubg[row0 + used:row0 + size] = -np.inf, np.inf

    def _pack(self, r: Resolved, grids: Mapping[str, np.ndarray]) -> np.ndarray:
        """The parameter vector of ``r`` on ``grids``: the bounds, each banded constraint's slots, the noise weight."""
        p: list[float] = [float(con.c) for con in r.constraints]
        for con in r.constraints:
            if con.name in self._slots:
                p += list(_slot_data(self._terms, np.asarray(grids[con.name], float)).flatten(order="F"))
        p.append(float(r.spec.noise_weight))
        return np.array(p, float)

    def rebind(self, r: Resolved, grids: Mapping[str, np.ndarray]) -> TunerNLP:
        """This NLP for another resolved problem of the same structure (:func:`~.cache.structure_key`): its own parameters."""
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
        n = len(self.free)
        if self.epigraph:  # the caller's point is log gains only: t starts at their worst |Z|, on its rows' boundary
            x0 = np.append(np.asarray(x0, float)[:n], float(self._worst_db(np.asarray(x0, float)[:n])))
        args: dict[str, Any] = {"x0": x0, "lbx": self.lbx, "ubx": self.ubx, "lbg": lbg, "ubg": ubg, "p": p}
        if lam_g0 is not None and lam_g0.size == self.lbg.size:
            args["lam_g0"] = lam_g0
        try:
            out = self.solver(**args)
        except RuntimeError as exc:  # CasADi raises on evaluation errors
            return NLPSolution(Status.SOLVER_ERROR, f"exception: {exc}", np.asarray(x0, float)[:n] if self.epigraph else np.asarray(x0, float), math.inf, 0)
        st = self.solver.stats()
        ret = str(st.get("return_status", "unknown"))
        status = IPOPT_STATUS.get(ret, Status.SOLVER_ERROR)
        return NLPSolution(
            status=status,
            return_status=ret,
            x=np.asarray(out["x"], float).ravel()[: n if self.epigraph else None],  # the log gains (and slacks), not t
            f=float(out["f"]),
            iterations=int(st.get("iter_count", 0)),
            lam_g=np.asarray(out["lam_g"], float).ravel(),
        )


def _slot_data(terms: Terms, g: np.ndarray) -> np.ndarray:
    """A banded constraint's parameter block: the data of its grid ``g`` (Hz) and of :data:`GRID_SLOTS` spare rows."""
    return terms.point_data(np.concatenate([g, np.full(GRID_SLOTS, g[0])]))
