"""The one cutting-plane loop, used by every backend.

A backend solves the problem on frequency grids from every start; the loop
then decides every constraint of each distinct local optimum exactly
(:func:`sea_tune.tuning.verify.check_all`). A candidate that passes is
certified. Otherwise the frequencies where it violates a banded constraint
join that constraint's grid (the candidate's own: every local optimum is a
trajectory of its own), and the backend re-solves it, at most
``spec.max_cuts`` times. The best certified answer wins. A violated constraint
that the free gains cannot move ends the loop at once: it is infeasible
whatever the grid. The tolerances are those of
:data:`sea_tune.tuning.tolerances.TOLERANCES`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..status import Status
from .backends.base import Backend, Infeasibility, Session
from .check import Check
from .constraints import ConstraintKind
from .formulation import RUN_DEFAULTS, Resolved, RunOptions, gains_at, initial_grids, objective_value
from .tolerances import TOLERANCES
from .verify import check_all


@dataclass(frozen=True)
class LoopResult:
    """Outcome of the cutting-plane loop with one backend.

    Attributes
    ----------
    status : Status
    values : dict or None
        Certified free-gain values (``status`` optimal).
    uncertified : dict or None
        The best candidate when none was certified.
    message : str
        For a failure, what happened in words.
    info : dict
        The backend's record and one entry per round.
    solver_failed : bool
        The status is the solver's own verdict on the gridded problem (so a
        backend may diagnose it), not one the loop proved.
    checks : list of Check or None
        The verified checks of ``values`` (so that nothing is proved twice).
    diagnosis : Infeasibility or None
        What the backend's elastic problem found, when asked for and the
        solver declared the first round infeasible.
    """

    status: Status
    values: Mapping[str, float] | None = None
    uncertified: Mapping[str, float] | None = None
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    solver_failed: bool = False
    checks: list[Check] | None = None
    diagnosis: Infeasibility | None = None


#: each violating frequency is cut with neighbours this far either side (relative): the violation of an
#: optimum that touches a bound moves a little at every cut, and a lone point lets it slip past (the
#: ideal cascaded PID's passivity dip near 1 Hz took more than 8 single cuts)
CUT_SPREAD = 0.005


def refine_grids(r: Resolved, grids: dict[str, np.ndarray], checks: list[Check]) -> list[Check]:
    """Add each failed check's violating frequencies, with neighbours, to its grid (cutting planes); a step
    target's violating times (s) to its time grid.

    Returns the checks that added points, carrying the points added (inside
    the constraint's band); point constraints have no grid.
    """
    bands = {c.name: (c.lo_hz, c.hi_hz) for c in r.constraints}
    timed = {c.name for c in r.constraints if c.timed}
    refined = []
    for c in checks:
        if c.ok or not c.violations or c.name not in grids:
            continue
        lo, hi = bands[c.name]
        if c.name in timed:  # a step target's cuts are times (s), the violations themselves (verify_step picks them)
            pts = np.unique(np.asarray(c.violations, float))
        else:
            pts = np.array([f * (1 + k * CUT_SPREAD) for f in c.violations for k in (-1, 0, 1)])
            pts = np.unique(pts[(pts > lo) & (pts <= hi)])
        new = np.setdiff1d(pts, grids[c.name])
        if new.size == 0:
            continue
        grids[c.name] = np.unique(np.concatenate([grids[c.name], new]))
        refined.append(replace(c, violations=tuple(float(x) for x in new)))
    return refined


def carried_cuts(r: Resolved, grids: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    """The cuts (Hz, by constraint) an answer on ``grids`` passes on as a continuation's ``warm_cuts``: every
    one its grid holds beyond the plain grid, inherited ones included.

    Down a chain they accumulate; past half the NLP's spare slots a
    continuation builds its NLP on the whole grid instead of filling slots
    (slower, the same problem). Passing on only a capped subset was tried: on
    the ideal cascaded PID's front it lost the quiet end's better branch
    (0.64 dB became 1.49 dB at the same bound).
    """
    plain = initial_grids(r)
    return {n: np.setdiff1d(g, plain[n]).tolist() for n, g in grids.items() if n in plain}


#: first-round failures that the backend's elastic problem is asked to explain
_DIAGNOSED = (Status.INFEASIBLE, Status.SOLVER_ERROR, Status.ITERATION_LIMIT)

#: a trajectory whose grid optimum is not below the best certified objective by this much is not refined (dB)
PRUNE_DB = 1e-9


@dataclass
class _Best:
    """The loop's running record over trajectories: the best certified answer and the best uncertified point."""

    best: tuple[float, Mapping[str, float], list[Check]] | None = None
    fallback: tuple[float, Mapping[str, float], list[str]] | None = None
    certified: list[float] = field(default_factory=list)


def run(backend: Backend, r: Resolved, start: Mapping[str, float] | None = None, *, opts: RunOptions = RUN_DEFAULTS,
        cache: Any = None, diagnose: bool = False) -> LoopResult:
    """Solve ``r`` with ``backend`` and cutting planes until an answer is certified or the cuts run out.

    Every distinct local optimum of the first round is the head of its own
    trajectory, with its own grid: in order of objective, each is verified
    and, while it fails, cut and re-solved (warm) up to ``spec.max_cuts``
    times. The best certified answer wins. A trajectory whose grid optimum
    is no better than an answer already certified is not refined: cuts only
    add constraints, so its local optimum can only rise (IPOPT finds local
    optima: a cold re-solve could in principle jump to a better basin, which
    pruning gives up). More starts add trajectories and keep every earlier
    one, so they do not make the answer worse.

    ``opts`` are the solve's run options, ``cache`` the caller's solver cache
    (see :meth:`~sea_tune.tuning.backends.base.Backend.session`). With
    ``diagnose``, a first round the solver declares infeasible is explained
    by the session (:attr:`LoopResult.diagnosis`).
    """
    session = backend.session(r, start, opts=opts, cache=cache)
    grids0 = initial_grids(r, opts)
    session.prepare(grids0)
    info: dict[str, Any] = session.info
    rounds: list[dict[str, Any]] = []
    info["rounds"] = rounds
    first = session.start({k: v.copy() for k, v in grids0.items()})
    rounds.append(dict(first.info))
    if first.status != Status.OPTIMAL or not first.candidates:
        status = first.status if first.status != Status.OPTIMAL else Status.SOLVER_ERROR
        # a solver that fails from every start is explained too: the targets that conflict, or a feasible point
        why = session.diagnose() if diagnose and status in _DIAGNOSED else None
        return LoopResult(status, None, None, first.message, info, solver_failed=True, diagnosis=why)
    words = {c.name: c.words for c in r.constraints}
    acc = _Best()
    records: list[dict[str, Any]] = []
    for k, cand in enumerate(first.candidates):
        grid_f = first.info.get("grid_objectives", [None] * len(first.candidates))[k]
        rec: dict[str, Any] = {"trajectory": k, "grid_objective": grid_f, "cuts": 0}
        records.append(rec)
        const_bad = _trajectory(session, r, k, cand, grid_f, {n: g.copy() for n, g in grids0.items()}, set(first.constant), rec, acc, info)
        if const_bad:
            w = "; ".join(words[n] for n in sorted(const_bad))
            msg = f"infeasible: {w} does not depend on the free gains {r.free} and is not met; free more gains or relax it."
            return LoopResult(Status.INFEASIBLE, None, None, msg, info)
    info["trajectories"] = records
    info["certified"] = len(acc.certified)
    if acc.certified:
        info["certified_objective_spread_db"] = max(acc.certified) - min(acc.certified)
    if acc.best is not None:
        return LoopResult(Status.OPTIMAL, acc.best[1], None, "", info, checks=acc.best[2])
    bad = acc.fallback[2] if acc.fallback else []
    msg = (f"no certified answer after {r.spec.max_cuts} grid refinements of {len(records)} local optima; the best "
           f"grid optimum violates: {'; '.join(words.get(n, n) for n in bad) or 'stability'}.")
    return LoopResult(Status.NOT_CERTIFIED, None, acc.fallback[1] if acc.fallback else None, msg, info)


def _trajectory(session: Session, r: Resolved, k: int, cand: Mapping[str, float], grid_f: float | None, grids: dict[str, np.ndarray],
                constant: set[str], rec: dict[str, Any], acc: _Best, info: dict[str, Any]) -> set[str]:
    """Verify trajectory ``k`` from its head ``cand`` and, while it fails, cut and re-solve it; record it in ``rec`` and ``acc``.

    Returns the violated constraints the free gains cannot move, when no
    answer is certified yet (then the problem is infeasible whatever the grid).
    """
    for cut in range(r.spec.max_cuts + 1):
        if acc.best is not None and grid_f is not None and grid_f >= acc.best[0] - PRUNE_DB:
            rec["status"] = "pruned"
            return set()
        checks, stable = check_all(r, gains_at(r, cand))
        violated = [c.name for c in checks if not c.ok] + ([] if stable else ["stability"])
        if not violated:
            f = objective_value(r, gains_at(r, cand))
            rec.update(status="certified", objective=f)
            acc.certified.append(f)
            if acc.best is None or f < acc.best[0]:
                acc.best = (f, dict(cand), checks)
                info["certified_round"] = cut
                info["cuts_hz"] = carried_cuts(r, grids)
            return set()
        rec["violated"] = violated
        const_bad = {c.name for c in checks if not c.ok and c.name in constant}
        if const_bad:
            if acc.best is not None:  # "constant" is judged numerically: never let it discard a certified answer
                rec["status"] = "not_certified"
                return set()
            return const_bad
        f_here = objective_value(r, gains_at(r, cand))
        if acc.fallback is None or f_here < acc.fallback[0]:
            acc.fallback = (f_here, dict(cand), violated)
        refined = refine_grids(r, grids, checks)
        if not refined or cut == r.spec.max_cuts:
            rec["status"] = "not_certified"
            return set()
        res = session.refine(k, grids, refined)
        info["rounds"].append(dict(res.info))
        rec["cuts"] = cut + 1
        if res.status != Status.OPTIMAL or not res.candidates:
            rec["status"] = str(res.status)  # a refine runs only after a fallback exists: not certified below
            return set()
        cand = res.candidates[0]
        grid_f = res.info.get("grid_objective", grid_f)
    return set()


def binding(r: Resolved, checks: list[Check], values: Mapping[str, float], constant: list[str]) -> list[str]:
    """Constraints met with equality that depend on the free gains, and gains at a bound."""
    timed = {c.name for c in r.constraints if c.timed}  # held step_margin inside their bounds by the NLP
    tol = {n: 2 * TOLERANCES.step_margin for n in timed}
    out = [c.name for c in checks if c.ok and c.slack <= tol.get(c.name, TOLERANCES.binding) and c.name not in constant]
    eq = next((c for c in r.constraints if c.equality), None)
    if eq is not None and eq.name not in constant:  # the window's two sides are the one target
        sides = {c.name for c in r.constraints if c.kind in (ConstraintKind.BANDWIDTH_LOW, ConstraintKind.BANDWIDTH_HIGH)}
        out = [n for n in out if n not in sides]
        out.insert(0, "bandwidth")
    for n, x in values.items():
        lo, hi = r.bounds[n]
        if abs(math.log(x / lo)) <= TOLERANCES.at_bound:
            out.append(f"bound:{n}>={lo:g}")
        elif abs(math.log(hi / x)) <= TOLERANCES.at_bound:
            out.append(f"bound:{n}<={hi:g}")
    return out
