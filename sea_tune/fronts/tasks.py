"""The tasks of a front's schedule: their keys, what they return, and the functions that run on a worker.

A worker function takes one plain-data argument and returns a plain dict
(``PointOutcome.to_dict()``, ``DesignOutcome.to_dict()`` or a
:func:`~sea_tune.fronts.executors.crash_record`), so that it crosses a
process pool or a Dask cluster; the caller reads it back with ``from_dict``
and uses the typed outcome from there on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from ..errors import SeaTuneError
from ..model.controllers import get_controller
from ..status import Status
from ..tuning.result import TuneResult
from .executors import crash_record
from .metrics import report_metrics, tracking_error

#: the kinds of task in a front's schedule
TASK_KINDS = ("anchor", "reference", "point")


@dataclass(frozen=True)
class TaskKey:
    """The name of one task of a front: hashable, and with a stable ``str()`` (``"pd/p3/cold"``).

    Attributes
    ----------
    controller : str
    kind : {"anchor", "reference", "point"}
    name : str
        The anchor's role (``"loud"``, ``"quiet"``) or the reference design
        (``"analytic"``, ``"reference"``); empty for a point.
    index : int
        The point's place in the sweep (tightest bound 0), or the anchor's
        part of its starts; -1 for a reference.
    cold : bool
        A chain head's cold solve, beside its warm start from the loud anchor.
    """

    controller: str
    kind: str
    name: str = ""
    index: int = -1
    cold: bool = False

    def __post_init__(self) -> None:
        if self.kind not in TASK_KINDS:
            raise ValueError(f"task kind must be one of {', '.join(TASK_KINDS)}, got {self.kind!r}")

    @classmethod
    def anchor(cls, controller: str, role: str, part: int) -> TaskKey:
        return cls(controller, "anchor", role, int(part))

    @classmethod
    def reference(cls, controller: str, which: str) -> TaskKey:
        return cls(controller, "reference", which)

    @classmethod
    def point(cls, controller: str, index: int, *, cold: bool = False) -> TaskKey:
        return cls(controller, "point", "", int(index), cold)

    def __str__(self) -> str:
        if self.kind == "anchor":
            return f"{self.controller}/{self.name}#{self.index}"
        if self.kind == "reference":
            return f"{self.controller}/ref:{self.name}"
        return f"{self.controller}/p{self.index}" + ("/cold" if self.cold else "")


def _failure(d: Any) -> tuple[str | None, str | None]:
    """``(user_error, crashed)`` of a record that is not a success (any value a task or its worker left)."""
    if isinstance(d, Mapping) and "user_error" in d:
        return str(d["user_error"]), None
    return None, str(d.get("crashed", d) if isinstance(d, Mapping) else d)


def _failure_dict(user_error: str | None, crashed: str | None) -> dict[str, Any]:
    return {"user_error": user_error} if user_error is not None else {"crashed": crashed}


@dataclass(frozen=True)
class PointOutcome:
    """What one tuning task returns: the tuning and its metrics, or why there is none.

    Attributes
    ----------
    result : dict or None
        The :class:`~sea_tune.tuning.result.TuneResult` as plain data
        (``to_dict()``); :meth:`tune_result` parses it. None when the task failed.
    metrics : dict
        Every metric of :mod:`sea_tune.fronts.metrics` of the tuning (empty without a report).
    user_error : str or None
        This point's targets cannot be posed (a :class:`~sea_tune.errors.SeaTuneError`).
    crashed : str or None
        Anything else that raised, in the task or its worker (:func:`~sea_tune.fronts.executors.crash_record`).
    """

    result: Mapping[str, Any] | None = None
    metrics: Mapping[str, float] = field(default_factory=dict)
    user_error: str | None = None
    crashed: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data, to cross a process boundary."""
        if self.result is None:
            return _failure_dict(self.user_error, self.crashed)
        return {"result": self.result, "metrics": self.metrics}

    @classmethod
    def from_dict(cls, d: Any) -> PointOutcome:
        """Inverse of :meth:`to_dict`; any other value (a crash record, a stray object) is a crash."""
        if isinstance(d, Mapping) and "result" in d:
            return cls(d["result"], dict(d.get("metrics") or {}))
        return cls(None, {}, *_failure(d))

    @property
    def certified(self) -> bool:
        """The tuner certified the design (status ``optimal``)."""
        return self.result is not None and self.result.get("status") == Status.OPTIMAL

    @property
    def objective(self) -> float | None:
        """The tuner's objective of a certified design (what a looser bound can only lower), else None."""
        return self.result.get("objective") if self.certified else None  # type: ignore[union-attr]

    @property
    def gains(self) -> dict[str, float] | None:
        """The gains of a certified design (a warm start), else None."""
        return self.result.get("gains") if self.certified else None  # type: ignore[union-attr]

    @property
    def cuts_hz(self) -> dict[str, list[float]] | None:
        """The grid cuts a certified design needed (its warm start's cuts), else None."""
        return None if self.gains is None else self.result.get("solver", {}).get("cuts_hz")  # type: ignore[union-attr]

    @property
    def metrics_or_none(self) -> dict[str, float] | None:
        """The metrics of a certified design, else None."""
        return dict(self.metrics) if self.certified and self.metrics else None

    @property
    def rank(self) -> tuple[bool, float]:
        """Order of outcomes: certified first, then by objective."""
        f = self.objective
        return (f is None, 0.0 if f is None else f)

    def tune_result(self) -> TuneResult | None:
        return None if self.result is None else TuneResult.from_dict(self.result)


@dataclass(frozen=True)
class DesignOutcome:
    """What one fixed design's task returns (the analytic tuning, the reference design), or why there is none.

    Attributes
    ----------
    gains : dict or None
    metrics : dict
    passive, stable : bool
        As the analysis reports them.
    user_error, crashed : str or None
        As in :class:`PointOutcome`.
    """

    gains: dict[str, float] | None = None
    metrics: Mapping[str, float] = field(default_factory=dict)
    passive: bool = False
    stable: bool = False
    user_error: str | None = None
    crashed: str | None = None

    @property
    def ok(self) -> bool:
        return self.user_error is None and self.crashed is None

    def to_dict(self) -> dict[str, Any]:
        """Plain data, to cross a process boundary."""
        if not self.ok:
            return _failure_dict(self.user_error, self.crashed)
        return {"gains": self.gains, "metrics": self.metrics, "passive": self.passive, "stable": self.stable}

    @classmethod
    def from_dict(cls, d: Any) -> DesignOutcome:
        """Inverse of :meth:`to_dict`; any other value is a crash."""
        if isinstance(d, Mapping) and "metrics" in d:
            return cls(d["gains"], dict(d["metrics"]), d["passive"], d["stable"])
        return cls(None, {}, False, False, *_failure(d))

    @property
    def metrics_or_none(self) -> dict[str, float] | None:
        """The metrics of a design that was drawn, else None."""
        return dict(self.metrics) if self.ok and self.metrics else None


# -------------------------------------------------------------- worker tasks


def solve_task(arg: Mapping[str, Any]) -> dict[str, Any]:
    """One tuning (runs on a worker): a :class:`PointOutcome` as plain data.

    ``arg`` holds ``problem``, ``controller``, ``spec`` and optionally
    ``warm``, ``warm_cuts`` and ``start_part`` (as :func:`sea_tune.tuning.solve.solve`
    takes them). A user error of this point's targets (a bandwidth the
    reference cannot reach, say) is the outcome's ``user_error``; anything
    else that raises, its ``crashed``.
    """
    from ..design.rules import closed_loop
    from ..tuning.solve import solve

    try:
        spec = arg["spec"]
        res = solve(arg["problem"], arg["controller"], spec, warm_start=arg.get("warm"), warm_cuts=arg.get("warm_cuts"),
                    start_part=arg.get("start_part"))
        if res.status != Status.OPTIMAL and spec.method == "auto" and res.solver.get("method", "").startswith("convex"):
            # the convex alpha path can stall on a tight noise budget that the NLP certifies: try it
            again = solve(arg["problem"], arg["controller"], replace(spec, method="nlp"), warm_start=arg.get("warm"),
                          warm_cuts=arg.get("warm_cuts"), start_part=arg.get("start_part"))
            if again.status == Status.OPTIMAL:
                res = replace(again, message=again.message + f" (the convex path ended {res.status}; solved with the NLP)")
        metrics = {}
        if res.report is not None:
            metrics = report_metrics(res.report, res.objective_parts)
            loop = closed_loop(arg["controller"], arg["problem"], res.gains)
            metrics["tracking_error"] = tracking_error(loop, arg["spec"].tracking_band_hz)
        return PointOutcome(res.to_dict(), metrics).to_dict()
    except SeaTuneError as exc:
        return PointOutcome(user_error=str(exc)).to_dict()
    except Exception as exc:  # noqa: BLE001 - a crash is this point's solver_error; the sweep goes on
        return crash_record(exc)


def design_task(arg: Mapping[str, Any]) -> dict[str, Any]:
    """Metrics of one fixed design (runs on a worker): a :class:`DesignOutcome` as plain data.

    ``arg`` holds ``problem``, ``controller``, ``spec`` and ``which``
    (``"analytic"`` or ``"reference"``).
    """
    from ..analysis.metrics import impedance_db_mean
    from ..analysis.summary import summarize
    from ..design.reference import reference_design
    from ..design.rules import analytic_gains, closed_loop
    from ..tuning.scenarios import scenarios_of

    prob, ctrl, spec = arg["problem"], get_controller(arg["controller"]), arg["spec"]
    try:
        if arg["which"] == "analytic":
            g = analytic_gains(ctrl, prob)
        else:
            target = spec.bandwidth_hz if spec.bandwidth_hz is not None else prob.target.bandwidth_hz
            target = math.sqrt(target[0] * target[1]) if isinstance(target, tuple) else target
            g, _ = reference_design(ctrl, prob, target if spec.budgets == "reference" else None,
                                    [sc.problem for sc in scenarios_of(prob, spec)[1:]])
        loop = closed_loop(ctrl, prob, g)
        rep = summarize(loop, prob)
        metrics = report_metrics(rep, {"impedance_db": impedance_db_mean(loop.Z, spec.impedance_band_hz or prob.analysis.impedance_band_hz)})
        metrics["tracking_error"] = tracking_error(loop, spec.tracking_band_hz)
        return DesignOutcome(g.as_dict(), metrics, rep.passive, rep.stable).to_dict()
    except SeaTuneError as exc:
        return DesignOutcome(user_error=str(exc)).to_dict()
    except Exception as exc:  # noqa: BLE001 - a reference that cannot be drawn is left out, not fatal
        return crash_record(exc)
