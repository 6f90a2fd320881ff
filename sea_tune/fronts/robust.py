"""Robustness of one tuning to errors in the plant's parameters: corners and seeded samples of the error box.

The gains stay fixed; the plant the controller runs on varies. For each
plant the loop is analysed on the problem's model (ideal or implementation),
with the same definitions as :func:`sea_tune.analysis.summary.summarize`:
exact stability, passivity on the certified band (exact for the ideal
model, proved on ``[0, f_p]`` for the sampled loop), min Re Z and where,
bandwidth, resonance peak and delay margin.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import json_safe, write_atomic
from ..errors import ParameterError, SeaTuneError
from ..model.controllers import Controller, get_controller
from ..model.gains import Gains
from ..model.problem import Problem, load_problem
from .executors import SerialExecutor, Task, run_graph

#: the plant parameters an error can be given for
PARAMETERS = ("inertia", "damping", "stiffness")


@dataclass(frozen=True)
class PlantCase:
    """One plant of the study and what the loop does on it.

    Attributes
    ----------
    kind : {"nominal", "corner", "sample"}
    errors : dict
        Relative error of each varied parameter (0.1 is +10 %).
    stable, passive : bool or None
        None when the analysis failed (``message`` says why).
    min_re_z : float
        Smallest Re Z on the certified band, N m s/rad; ``min_re_z_hz`` where, Hz.
    bandwidth_hz, peak_db, delay_margin_ms : float
    """

    kind: str
    errors: dict[str, float]
    stable: bool | None = None
    passive: bool | None = None
    min_re_z: float = math.nan
    min_re_z_hz: float = math.nan
    bandwidth_hz: float = math.nan
    peak_db: float = math.nan
    delay_margin_ms: float = math.nan
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return json_safe(self.__dict__.copy())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PlantCase:
        nan = {"min_re_z", "min_re_z_hz", "bandwidth_hz", "peak_db", "delay_margin_ms"}
        return cls(**{k: (math.inf if k in ("min_re_z_hz", "bandwidth_hz", "delay_margin_ms") else math.nan)
                      if (k in nan and x is None) else x for k, x in d.items()})


@dataclass(frozen=True)
class RobustnessReport:
    """The result of :func:`robustness`.

    Attributes
    ----------
    controller : str
    gains : dict
    errors : dict
        The error box: ``{parameter: relative half-width}``.
    model : str
    cases : tuple of PlantCase
        The nominal plant first, then the corners, then the samples.
    bandwidth_hz, peak_db : (float, float)
        Spread (min, max) over the plants where the loop is stable.
    stable_fraction, passive_fraction : float
        Fractions of all plants (nominal, corners and samples) whose loop is
        stable, and stable and passive over the certified band.
    worst_margin : dict
        ``{"min_re_z", "hz", "errors"}``: the smallest Re Z on the band over
        all stable plants, where it occurs and on which plant.
    worst_delay_margin : dict
        ``{"delay_ms", "errors"}``: the smallest delay margin (0 for an unstable plant).
    """

    controller: str
    gains: dict[str, float]
    errors: dict[str, float]
    model: str
    cases: tuple[PlantCase, ...]
    bandwidth_hz: tuple[float, float] = (math.nan, math.nan)
    peak_db: tuple[float, float] = (math.nan, math.nan)
    stable_fraction: float = math.nan
    passive_fraction: float = math.nan
    worst_margin: dict[str, Any] = field(default_factory=dict)
    worst_delay_margin: dict[str, Any] = field(default_factory=dict)

    @property
    def nominal(self) -> PlantCase:
        return self.cases[0]

    def to_dict(self) -> dict[str, Any]:
        return json_safe({
            "controller": self.controller, "gains": self.gains, "errors": self.errors, "model": self.model,
            "bandwidth_hz": list(self.bandwidth_hz), "peak_db": list(self.peak_db),
            "stable_fraction": self.stable_fraction, "passive_fraction": self.passive_fraction,
            "worst_margin": self.worst_margin, "worst_delay_margin": self.worst_delay_margin,
            "cases": [c.to_dict() for c in self.cases],
        })

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RobustnessReport:
        return summarise(d["controller"], d["gains"], d["errors"], d["model"], [PlantCase.from_dict(c) for c in d["cases"]])

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def write(self, path: str | Path, *, field: str = "path") -> Path:
        """Write the JSON atomically (see :func:`sea_tune._io.write_atomic`)."""
        return write_atomic(path, self.to_json() + "\n", field)


def plant_task(arg: Mapping[str, Any]) -> dict[str, Any]:
    """Analyse one varied plant (runs on a worker); a failure is a record with a message."""
    from ..analysis.summary import summarize
    from ..design.rules import closed_loop

    prob, errs = arg["problem"], arg["errors"]
    try:
        p = prob.with_plant_errors(errs)  # the plant is off; the controller's model (DOB, AF) is not
        ctrl = get_controller(arg["controller"])
        rep = summarize(closed_loop(ctrl, p, ctrl.gains_from_dict(arg["gains"])), p)
        return {"stable": rep.stable, "passive": rep.passive, "min_re_z": rep.min_re_z, "min_re_z_hz": rep.min_re_z_hz,
                "bandwidth_hz": rep.bandwidth_hz, "peak_db": rep.resonance_peak_db,
                "delay_margin_ms": rep.margins.get("delay_ms", math.nan)}
    except Exception as exc:  # noqa: BLE001 - one plant that cannot be analysed is that plant's record
        return {"message": f"{type(exc).__name__}: {exc}"}


def error_box(errors: Mapping[str, float], samples: int, corners: bool, seed: int) -> list[tuple[str, dict[str, float]]]:
    """The plants of the study as relative errors: nominal, then the corners, then seeded uniform samples."""
    names = [k for k in PARAMETERS if k in errors]
    out: list[tuple[str, dict[str, float]]] = [("nominal", {k: 0.0 for k in names})]
    if corners:
        for signs in itertools.product((-1.0, 1.0), repeat=len(names)):
            out.append(("corner", {k: s * errors[k] for k, s in zip(names, signs)}))
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        u = rng.uniform(-1.0, 1.0, size=len(names))
        out.append(("sample", {k: float(x * errors[k]) for k, x in zip(names, u)}))
    return out


def _plant_input(prob: Problem, controller: str, gains: dict[str, float], errors: dict[str, float]) -> Any:
    """The input builder of one plant's task (a closure over that plant's errors)."""
    return lambda _deps: {"problem": prob, "controller": controller, "gains": gains, "errors": errors}


def robustness(
    problem: Problem | str | Path | None = None,
    controller: str = "cpid",
    gains: Gains | Mapping[str, float] | Any | None = None,
    errors: Mapping[str, float] | None = None,
    samples: int = 32,
    corners: bool = True,
    *,
    seed: int = 0,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RobustnessReport:
    """How one tuning fares when the plant is not the one it was tuned for.

    Parameters
    ----------
    problem : Problem, path or None
        Its model (ideal or implementation) is the one analysed.
    controller : str
    gains : Gains, dict, TuneResult or None
        Default: the problem's reference design (the paper's analytic tuning;
        for cpid the problem's ``[cpid]`` gains).
    errors : dict, optional
        Relative half-widths of the error box, ``{"inertia": 0.1, "stiffness": 0.1}``
        (the default), over ``inertia``, ``damping`` and ``stiffness``; each in (0, 1).
    samples : int
        Seeded uniform samples of the box, besides the nominal plant and the corners.
    corners : bool
        Include the box's 2^n corners.
    seed : int
    executor : concurrent.futures.Executor, optional
        As for :func:`~sea_tune.fronts.run.front`; default serial.
    progress : callable, optional
        ``progress(done, total)`` in plants.

    Returns
    -------
    RobustnessReport

    Raises
    ------
    SeaTuneError
        Bad input (before anything runs): an unknown parameter, an error
        outside (0, 1), gains of the wrong controller.
    """
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    ctrl = get_controller(controller)
    errs = dict(errors if errors is not None else {"inertia": 0.1, "stiffness": 0.1})
    _check_study(errs, samples, seed)
    flat = _gains(ctrl, prob, gains).as_dict()
    box = error_box(errs, samples, corners, seed)
    tasks = [Task(f"plant{i}", plant_task, _plant_input(prob, ctrl.name, flat, e)) for i, (_, e) in enumerate(box)]
    got = run_graph(executor or SerialExecutor(), tasks, progress)
    cases = [_case(kind, e, got[f"plant{i}"]) for i, (kind, e) in enumerate(box)]
    return summarise(ctrl.name, flat, errs, prob.model, cases)


def _check_study(errs: Mapping[str, Any], samples: Any, seed: Any) -> None:
    """The errors of a study's box, samples and seed, raised before anything runs."""
    unknown = sorted(set(errs) - set(PARAMETERS))
    if unknown or not errs:
        raise ParameterError(f"errors: unknown or no parameter(s) {unknown}; give relative errors of {', '.join(PARAMETERS)}")
    for k, e in errs.items():
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not 0.0 < e < 1.0:
            raise ParameterError(f"errors.{k} must be a relative error between 0 and 1 (0.1 is +-10 %), got {e!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or not 0 <= samples <= 100000:
        raise ParameterError(f"samples must be a whole number from 0 to 100000, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")


def _gains(ctrl: Controller, prob: Problem, gains: Gains | Mapping[str, float] | Any | None) -> Gains:
    """The gains studied: the analytic tuning by default, else ``gains`` (Gains, a dict or a TuneResult) checked."""
    from ..design.rules import analytic_gains

    if gains is None:
        g = analytic_gains(ctrl, prob)
    elif isinstance(gains, Gains):
        g = gains
    elif hasattr(gains, "gains") and hasattr(gains, "status"):  # a TuneResult
        if gains.gains is None:
            raise ParameterError(f"gains: the result ({gains.status}) has no gains")
        g = gains.gains
    elif isinstance(gains, Mapping):
        try:
            g = ctrl.gains_from_dict(gains)
        except SeaTuneError:
            raise
        except (KeyError, TypeError) as exc:
            raise ParameterError(f"gains: not the gains of {ctrl.name} ({exc}); give {ctrl.gains_type.__name__} fields") from None
    else:
        raise ParameterError(f"gains must be Gains, a dict or a TuneResult, got {type(gains).__name__}")
    if not isinstance(g, ctrl.gains_type):
        raise ParameterError(f"gains: {ctrl.name} takes {ctrl.gains_type.__name__}, got {type(g).__name__}")
    return g


def _case(kind: str, errors: dict[str, float], rec: Any) -> PlantCase:
    """The :class:`PlantCase` of one plant task's record (a failure keeps its message)."""
    if not isinstance(rec, Mapping) or "stable" not in rec:
        msg = rec.get("message") or rec.get("crashed") if isinstance(rec, Mapping) else str(rec)
        return PlantCase(kind, errors, message=str(msg))
    return PlantCase(kind, errors, **{k: rec[k] for k in ("stable", "passive", "min_re_z", "min_re_z_hz", "bandwidth_hz",
                                                          "peak_db", "delay_margin_ms")})


def summarise(controller: str, gains: Mapping[str, float], errors: Mapping[str, float], model: str,
              cases: list[PlantCase]) -> RobustnessReport:
    """The spreads, fractions and worst cases of a list of plant cases."""
    n = len(cases)
    stable = [c for c in cases if c.stable]
    spread = lambda vals: (min(vals), max(vals)) if vals else (math.nan, math.nan)  # noqa: E731
    bw = spread([c.bandwidth_hz for c in stable if math.isfinite(c.bandwidth_hz)])
    pk = spread([c.peak_db for c in stable if math.isfinite(c.peak_db)])
    worst = min(stable, key=lambda c: c.min_re_z, default=None)
    margin = {} if worst is None else {"min_re_z": worst.min_re_z, "hz": worst.min_re_z_hz, "errors": worst.errors}
    dl = [c for c in cases if c.stable is not None]
    wd = min(dl, key=lambda c: c.delay_margin_ms if c.stable else 0.0, default=None)
    delay = {} if wd is None else {"delay_ms": wd.delay_margin_ms if wd.stable else 0.0, "errors": wd.errors}
    return RobustnessReport(controller, dict(gains), dict(errors), model, tuple(cases), bw, pk,
                            len(stable) / n if n else math.nan, sum(bool(c.passive) for c in cases) / n if n else math.nan,
                            margin, delay)
