"""Run a front's plan: the anchors, the warm-started chains and the repairs, on any executor.

**Schedule.** Three waves, each a :func:`~sea_tune.fronts.executors.run_graph`:

1. the anchors (each NLP anchor split into ``ANCHOR_PARTS`` parts of its
   starts, the better certified part kept) and the reference designs;
2. the chains: the points, ordered from the tightest bound to the loosest,
   are cut into ``FrontSpec.chains`` chains (a fixed number, whatever the
   executor). Each chain runs from its loosest bound to its tightest: its
   first point is solved cold and from the loud anchor, the better kept (the
   loosest of all, which the loud anchor meets, from the anchor alone), and
   each next one starts from the point before (that one start only);
3. repairs (``FrontSpec.repair_rounds``): every point that a certified
   design known to meet its bound beats by more than ``REPAIR_DB`` (a
   tighter point's; on a noise path any design within its budgets), or that
   failed, is re-solved from the best of them.

Every task's input comes from results only, so the front is the same, bit
for bit but for wall times, on any executor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.problem import Problem
from ..tuning.spec import TuneSpec
from .collect import assemble
from .executors import SerialExecutor, Task, run_graph
from .metrics import Metric
from .plan import ANCHOR_PARTS, BUDGET_RTOL, NOISE_KINDS, REFERENCES, GridPoint, Plan, Sweep, point_grid, preflight
from .result import Front
from .spec import FrontSpec
from .tasks import DesignOutcome, PointOutcome, TaskKey, design_task, solve_task

#: a point is re-solved when a design known to meet its bound is better by more than this (dB): smaller
#: differences are one design found to the solver's accuracy, and re-solving them buys nothing
REPAIR_DB = 1e-3

Best = dict[TaskKey, tuple[PointOutcome, bool]]  # each point's best outcome so far, and whether a repair gave it


def front(
    problem: Problem | str | Path | None = None,
    controllers: str | Iterable[str] = ("cpid",),
    x: str = "noise_rms",
    y: str = "impedance_db",
    points: int = 20,
    spec: TuneSpec | None = None,
    executor: Executor | None = None,
    *,
    front_spec: FrontSpec | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Front:
    """The trade-off front of each controller in ``x`` and ``y``, every point a certified tuning.

    Parameters
    ----------
    problem : Problem, path or None
        None: the built-in default problem; its model (the implementation
        unless the problem is ``.ideal()``) is the one tuned.
    controllers : str or iterable of str
        Registry names, e.g. ``["cpid", "pd-dob", "fsft-af"]``.
    x, y : str
        Metric names (:mod:`sea_tune.fronts.metrics`); one must be
        ``impedance_db``, the tuner's objective; the other is swept as a bound.
    points : int
        Points per controller (at least 2).
    spec : TuneSpec, optional
        The tuning spec every point starts from; default the problem's
        ``[tune]`` table. The swept bound replaces its own field.
    executor : concurrent.futures.Executor, optional
        Where the tunings run (:mod:`sea_tune.fronts.executors`); default serial, in this process.
    front_spec : FrontSpec, optional
        Method, range, chains, warm starts.
    progress : callable, optional
        ``progress(done, total)``, counting finished points (anchors and references included).

    Returns
    -------
    Front

    Raises
    ------
    SeaTuneError
        Bad input, before anything is dispatched: an unknown metric or
        controller, x equal to y, fewer than 2 points, a spec the controller
        cannot be tuned with.
    """
    return run_plan(preflight(problem, controllers, x, y, points, spec, front_spec), executor, progress)


def run_plan(plan: Plan, executor: Executor | None = None, progress: Callable[[int, int], None] | None = None) -> Front:
    """Sweep a :func:`~sea_tune.fronts.plan.preflight` plan on ``executor`` (default serial); see :func:`front`."""
    ex = executor or SerialExecutor()
    fs = plan.front_spec
    # the anchors' and references' tasks, and a first estimate of the chains' (set exactly once they are planned)
    count = _Progress(progress, sum(len(sw.anchors) * ANCHOR_PARTS + len(REFERENCES) + plan.points
                                    + min(fs.chains, plan.points) for sw in plan.sweeps))
    anchors, refs = _first_wave(plan, ex, count)
    grids = {sw.ctrl.name: point_grid(plan, sw, anchors[sw.ctrl.name], refs[sw.ctrl.name].get("reference"))
             for sw in plan.sweeps}
    tasks = [t for sw in plan.sweeps for t in _chain_tasks(plan, sw.ctrl.name, grids[sw.ctrl.name],
                                                           anchors[sw.ctrl.name].get("loud"))]
    count.total = count.done + len(tasks)  # now known: the chains' tasks
    got = run_graph(ex, tasks, count.step)
    best: Best = {}
    for sw in plan.sweeps:
        for k in range(len(grids[sw.ctrl.name])):
            key = TaskKey.point(sw.ctrl.name, k)
            tried = (PointOutcome.from_dict(got[q]) for q in (key, replace(key, cold=True)) if q in got)
            best[key] = (min(tried, key=lambda o: o.rank), False)
    if fs.method == "epsilon" and plan.axes.swept.kind != "bandwidth_hz":
        _repair(plan, ex, count, grids, anchors, best)
    return assemble(plan, grids, anchors, refs, best)


# ------------------------------------------------------ wave 1: anchors and references


def _first_wave(plan: Plan, ex: Executor, count: _Progress) -> tuple[dict[str, dict[str, PointOutcome]],
                                                                      dict[str, dict[str, DesignOutcome]]]:
    """The anchors' and the reference designs' outcomes, ``{controller: {role or which: outcome}}``."""
    tasks = []
    for sw in plan.sweeps:
        c = sw.ctrl.name
        for role, sp in sw.anchors.items():
            # the anchors are the sweep's most expensive cold solves, and everything after waits for them:
            # an NLP anchor is split into parts of its starts (the better certified part is the solve)
            parts = sw.parts[role]
            for part in range(parts):
                arg = _solve_arg(plan.problem, c, sp, start_part=(part, parts) if parts > 1 else None)
                tasks.append(Task(TaskKey.anchor(c, role, part), solve_task, _const(arg)))
        for which in REFERENCES:
            arg = {"problem": plan.problem, "controller": c, "spec": plan.spec, "which": which}
            tasks.append(Task(TaskKey.reference(c, which), design_task, _const(arg)))
    got = run_graph(ex, tasks, count.step)
    anchors = {sw.ctrl.name: {role: min((PointOutcome.from_dict(got[TaskKey.anchor(sw.ctrl.name, role, part)])
                                         for part in range(sw.parts[role])), key=lambda o: o.rank)
                              for role in sw.anchors} for sw in plan.sweeps}
    refs = {sw.ctrl.name: {which: DesignOutcome.from_dict(got[TaskKey.reference(sw.ctrl.name, which)])
                           for which in REFERENCES} for sw in plan.sweeps}
    return anchors, refs


# ------------------------------------------------------------------ wave 2: chains


def _chain_tasks(plan: Plan, c: str, grid: Sequence[GridPoint], loud: PointOutcome | None) -> list[Task]:
    """The chains of one controller's points, each from its loosest bound to its tightest."""
    tasks: list[Task] = []
    for block in np.array_split(np.arange(len(grid)), min(plan.front_spec.chains, max(1, len(grid)))):
        steps: list[tuple[TaskKey, ...]] = []  # the keys of each point solved so far, the chain's last one last
        for k in block[::-1]:
            key = TaskKey.point(c, k)
            if steps:  # from the point before
                tasks.append(_from_chain(key, plan.problem, c, _warm(grid[k].spec, plan.front_spec), tuple(steps)))
                steps.append((key,))
            else:
                head = _head_tasks(plan, c, grid, int(k), loud)
                tasks += head
                steps.append(tuple(t.key for t in head))
    return tasks


def _head_tasks(plan: Plan, c: str, grid: Sequence[GridPoint], k: int, loud: PointOutcome | None) -> list[Task]:
    """A chain's first point: from the loud anchor and cold (the better is kept), or cold only without the anchor.

    The warm start (one start) continues the loosest bounds' branch down,
    where a cold solve can settle in another basin. The loosest bound of all
    is solved from the loud anchor only, whose cold solve that was (its own
    metric is within that bound, so the bound does not bind there).
    """
    key, sp = TaskKey.point(c, k), grid[k].spec
    if loud is None or loud.gains is None:  # cold, with the spec's multistart
        return [Task(key, solve_task, _const(_solve_arg(plan.problem, c, sp)))]
    warm = Task(key, solve_task, _const(_solve_arg(plan.problem, c, _warm(sp, plan.front_spec), loud)))
    if k == len(grid) - 1 and _loud_within(loud, plan.axes.swept, grid[k].epsilon):
        return [warm]
    return [warm, Task(replace(key, cold=True), solve_task, _const(_solve_arg(plan.problem, c, sp)))]


def _from_chain(key: TaskKey, prob: Problem, controller: str, spec: TuneSpec, steps: Sequence[tuple[TaskKey, ...]]) -> Task:
    """A tuning task warm-started from a chain: the best certified result of its latest step that has one,
    with the grid cuts that result needed."""
    deps = tuple(k for step in steps for k in step)

    def payload(got: Mapping[TaskKey, Any]) -> dict[str, Any]:
        for step in reversed(steps):
            ok = [o for o in (PointOutcome.from_dict(got[k]) for k in step) if o.objective is not None]
            if ok:
                return _solve_arg(prob, controller, spec, min(ok, key=lambda o: o.objective))
        return _solve_arg(prob, controller, spec)

    return Task(key, solve_task, payload, deps)


# ----------------------------------------------------------------- wave 3: repairs


def _repair(plan: Plan, ex: Executor, count: _Progress, grids: Mapping[str, Sequence[GridPoint]],
            anchors: Mapping[str, Mapping[str, PointOutcome]], best: Best) -> None:
    """Up to ``repair_rounds`` rounds of re-solving each point that a known design beats; updates ``best``."""
    for _ in range(plan.front_spec.repair_rounds):
        tasks = [t for sw in plan.sweeps for t in _repair_tasks(plan, sw, grids[sw.ctrl.name], anchors[sw.ctrl.name], best)]
        if not tasks:
            break
        for key, rec in run_graph(ex, tasks, count.extra).items():
            out = PointOutcome.from_dict(rec)
            if out.rank < best[key][0].rank:
                best[key] = (out, True)


def _repair_tasks(plan: Plan, sw: Sweep, grid: Sequence[GridPoint], anchors: Mapping[str, PointOutcome],
                  best: Best) -> list[Task]:
    """One round's re-solves of one controller's points.

    Every certified design known to meet a point's bound is a start for it:
    a tighter point's, and on a noise path any design (an anchor, another
    point) within its bound. A point that one of them beats is re-solved
    from the best of them.
    """
    c, swept = sw.ctrl.name, plan.axes.swept
    noise = swept.kind in NOISE_KINDS
    pool = list(anchors.values()) if noise and sw.spec.noise_weight == 0 else []
    outs = [best[TaskKey.point(c, k)][0] for k in range(len(grid))]
    tasks = []
    for k, gp in enumerate(grid):
        known = [o for o in pool + outs if _within(o, swept, gp.epsilon)] if noise else outs[:k]
        starts = [o for o in known if _impedance(o) is not None]
        if not starts:
            continue
        start = min(starts, key=_impedance)
        f = outs[k].objective
        if f is None or f > _impedance(start) + REPAIR_DB:
            tasks.append(Task(TaskKey.point(c, k), solve_task, _const(_solve_arg(plan.problem, c, _warm(gp.spec, plan.front_spec), start))))
    return tasks


# ------------------------------------------------------------------------ helpers


def _solve_arg(prob: Problem, controller: str, spec: TuneSpec, warm: PointOutcome | None = None,
               start_part: tuple[int, int] | None = None) -> dict[str, Any]:
    """The argument of :func:`~sea_tune.fronts.tasks.solve_task`: cold, or warm-started from a certified outcome."""
    return {"problem": prob, "controller": controller, "spec": spec, "warm": None if warm is None else warm.gains,
            "warm_cuts": None if warm is None else warm.cuts_hz, "start_part": start_part}


def _warm(spec: TuneSpec, fs: FrontSpec) -> TuneSpec:
    """The spec of a warm-started point: ``FrontSpec.warm_multistart`` starts at most."""
    return replace(spec, multistart=min(fs.warm_multistart, spec.multistart))


def _impedance(out: PointOutcome) -> float | None:
    """The impedance of a certified outcome: the points' objective when their spec has no noise weight."""
    m = out.metrics_or_none
    return None if m is None else m.get("impedance_db")


def _within(out: PointOutcome, swept: Metric, eps: float) -> bool:
    """A certified design whose swept noise metric is within ``eps`` (with the path's margin)."""
    m = out.metrics_or_none
    return m is not None and m.get(swept.name, float("inf")) <= eps / (1 + BUDGET_RTOL)


def _loud_within(loud: PointOutcome, swept: Metric, eps: float) -> bool:
    """The loud anchor meets the loosest bound of a noise sweep (always, by the grid's construction)."""
    return swept.kind in NOISE_KINDS and _within(loud, swept, eps)


def _const(arg: Any) -> Callable[[Mapping[Any, Any]], Any]:
    return lambda _deps: arg


class _Progress:
    """Counts finished points across the waves for one ``progress(done, total)`` callback."""

    def __init__(self, fn: Callable[[int, int], None] | None, total: int) -> None:
        self.fn, self.total, self.done = fn, total, 0

    def extra(self, _done: int, _n: int) -> None:
        """A repair: not one of the points counted up front, so the bar shows it by its own count."""
        if self.fn is not None:
            self.fn(self.done, self.total)

    def step(self, _done: int, _n: int) -> None:
        self.done = min(self.done + 1, self.total)
        if self.fn is not None:
            self.fn(self.done, self.total)
