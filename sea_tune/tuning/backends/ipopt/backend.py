"""The NLP backend: gain tuning with CasADi and IPOPT, for any set of free gains.

Every start is solved on the initial grids; each distinct local optimum then
refines its own grid, warm-started (:class:`_IpoptSession`). Starts that
IPOPT declares infeasible get a phase-1 (elastic) solve first; when every
start fails, :meth:`_IpoptSession.diagnose` returns the elastic problem's
slacks, which :mod:`sea_tune.tuning.solve` words.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...._fork import fork_map
from ....status import Status
from ...check import Check
from ...formulation import RUN_DEFAULTS, Resolved, RunOptions, initial_grids
from ...starts import start_points, values_from_log
from ..base import Backend, BackendResult, Infeasibility, Session
from .cache import THREAD_CACHES, NLPCache
from .nlp import GRID_SLOTS, IPOPT_STATUS, GridState, NLPSolution, TunerNLP
from .settings import DEFAULT_SETTINGS, IpoptSettings

PHASE1_FEASIBLE = 1e-7  # total slack of the elastic problem below which its point is feasible on the grid


#: two local optima closer than this in every log-gain are one (IPOPT's tolerance is far below it)
SAME_OPTIMUM = 1e-5


@dataclass(frozen=True)
class _Started:
    """One start's outcome on the first grid: its solution, and the phase-1 solve before it if one ran."""

    sol: NLPSolution
    phase1: NLPSolution | None = None
    restored: bool = False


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

    def __init__(self, r: Resolved, opts: RunOptions, cache: NLPCache, settings: IpoptSettings) -> None:
        self.r, self.opts, self.cache, self.settings = r, opts, cache, settings
        self.starts = start_points(r, r.spec.multistart, opts)
        self._all_starts = len(self.starts)
        if opts.start_part is not None:
            k, m = opts.start_part
            self.starts = self.starts[k::m]
        self.trajs: list[_Trajectory] = []
        #: the phase-1 solves of the starts IPOPT declared infeasible, for the diagnosis
        self.phase1: list[NLPSolution] = []
        self.info = {"method": "nlp (CasADi + IPOPT)", "starts": len(self.starts), "iterations": 0, "constant": []}

    def _nlp(self, grids: Mapping[str, np.ndarray], elastic: bool = False) -> TunerNLP:
        return self.cache.nlp(self.r, grids, elastic=elastic, settings=self.settings)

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
        plain = initial_grids(self.r)
        extra = {n: np.setdiff1d(g, plain[n]) for n, g in grids.items()}
        fits = all(e.size <= GRID_SLOTS // 2 for e in extra.values())
        nlp = self._nlp(plain if fits else grids)
        build = time.perf_counter() - tb
        base = nlp.state()
        if fits:
            for n, e in extra.items():
                if e.size:
                    nlp.add_points(base, n, e)
        # the starts shared with a forked child on a second core where that is safe (sea_tune._fork): each
        # start's result is the same wherever it runs
        home = os.getpid()
        done = self._restore(grids, nlp, base, self._map(lambda i: self._first(grids, nlp, base, i, home), len(self.starts)))
        sols = [d.sol for d in done]
        ph1 = [d.phase1 for d in done if d.phase1 is not None]
        if ph1:
            self.phase1 += ph1  # the diagnosis reuses them if every start fails
            self.info["restored"] = self.info.get("restored", 0) + sum(d.restored for d in done)
        self.info["iterations"] += sum(s.iterations for s in sols) + sum(s.iterations for s in ph1)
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

    def _map(self, fn: Callable[[int], _Started], n: int) -> list[_Started]:
        """``[fn(0), ..., fn(n - 1)]``, shared with a forked child (:func:`~sea_tune._fork.fork_map`) unless IPOPT
        prints its iterations (a child's output would interleave with this process's, or be lost at its exit)."""
        return fork_map(fn, n) if self.settings.print_level == 0 else [fn(i) for i in range(n)]

    def _first(self, grids: Mapping[str, np.ndarray], nlp: TunerNLP, base: GridState, i: int, home: int) -> _Started:
        """Start ``i`` on the first grid; where IPOPT declares it infeasible, its phase 1 too (:meth:`_restore`), but
        only in the session's own process (pid ``home``): a forked child leaves it to the parent, whose cache keeps
        the elastic NLP."""
        sol = nlp.solve(self.starts[i], None, base)
        if sol.status != Status.INFEASIBLE or os.getpid() != home:
            return _Started(sol)
        return self._phase1(nlp, self._nlp(grids, elastic=True), base, i, sol)

    def _restore(self, grids: Mapping[str, np.ndarray], nlp: TunerNLP, base: GridState,
                 done: list[_Started]) -> list[_Started]:
        """Starts where IPOPT declared local infeasibility and no phase 1 ran yet: find a feasible point first
        (phase 1), then re-solve.

        IPOPT's own restoration stalls from a start that violates passivity
        (the ideal cascaded PID's Table 2 gains, most random starts): it
        declared 19 of 20 single-start runs infeasible. The elastic problem
        (minimum total violation) from the same start finds a feasible point;
        the real problem from there converges. It is built in this process,
        once and only when needed (during the first round if this process
        met such a start, else here), before its solves are shared with a
        child: a child's own build would be lost to this process's cache (a
        robust problem's elastic NLP takes seconds, and a sweep needs it at
        every point).
        """
        bad = [i for i, d in enumerate(done) if d.sol.status == Status.INFEASIBLE and d.phase1 is None]
        if not bad:
            return done
        el = self._nlp(grids, elastic=True)
        out = list(done)
        for i, d in zip(bad, self._map(lambda j: self._phase1(nlp, el, base, bad[j], done[bad[j]].sol), len(bad))):
            out[i] = d
        return out

    def _phase1(self, nlp: TunerNLP, el: TunerNLP, base: GridState, i: int, sol: NLPSolution) -> _Started:
        """Start ``i``, declared infeasible (``sol``): the elastic problem from it, then the real one from there."""
        ph1 = el.solve(np.concatenate([self.starts[i], np.ones(len(self.r.constraints))]))
        if ph1.status != Status.OPTIMAL or ph1.f > PHASE1_FEASIBLE:
            return _Started(sol, ph1)
        again = nlp.solve(ph1.x[:len(self.r.free)], None, base)
        return _Started(again, ph1, True) if again.status == Status.OPTIMAL else _Started(sol, ph1)

    def diagnose(self) -> Infeasibility:
        """Explain infeasibility: minimise the total violation with one slack per constraint (the session's
        phase-1 solves when every start needed one)."""
        r, opts = self.r, self.opts
        best = None
        if self.phase1 and opts.start_part is None and len(self.phase1) == self._all_starts:
            # the session's phase-1 solves, from every one of its starts on the same grid
            best = min((s for s in self.phase1 if s.status == Status.OPTIMAL), key=lambda s: s.f, default=None)
        if best is None:
            el = self._nlp(initial_grids(r, opts), elastic=True)
            for xg in start_points(r, max(2, r.spec.multistart), opts):
                sol = el.solve(np.concatenate([xg, np.ones(len(r.constraints))]))
                if sol.status == Status.OPTIMAL and (best is None or sol.f < best.f):
                    best = sol
        if best is None:
            return Infeasibility("IPOPT", found=False)
        n = len(r.free)
        slacks = {c.name: float(s) for c, s in zip(r.constraints, best.x[n:])}
        return Infeasibility("IPOPT", found=True, feasible=best.f <= PHASE1_FEASIBLE, slacks=slacks, log_values=tuple(best.x[:n]))

    def round(self, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        return self.start(grids) if not self.trajs else self.refine(0, grids, refined)

    def refine(self, k: int, grids: Mapping[str, np.ndarray], refined: Sequence[Check]) -> BackendResult:
        t = self.trajs[k]
        build = 0.0
        if not all(t.nlp.add_points(t.state, c.name, c.violations) for c in refined):
            tb = time.perf_counter()  # out of spare slots: this trajectory gets its own NLP on its grown grid
            t.nlp = self._nlp(grids)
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
    """CasADi + IPOPT on the gridded problem in log-gains, for any free gains, on either model.

    Parameters
    ----------
    settings : IpoptSettings
        IPOPT's options for every NLP this backend builds.
    """

    name = "ipopt"
    method = "nlp"
    accepts = "any"
    models = frozenset({"ideal", "implementation"})
    STATUS_MAP = IPOPT_STATUS

    def __init__(self, settings: IpoptSettings = DEFAULT_SETTINGS) -> None:
        self.settings = settings

    def applies(self, r: Resolved) -> bool:
        return True

    def session(self, r: Resolved, start: Mapping[str, float] | None = None, *, opts: RunOptions = RUN_DEFAULTS,
                cache: Any = None) -> Session:
        """A session on ``r``; ``cache`` is the caller's :class:`NLPCache` (None: this thread's)."""
        return _IpoptSession(r, opts, cache if cache is not None else THREAD_CACHES.current(), self.settings)
