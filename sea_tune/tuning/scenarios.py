"""The scenarios a design must survive: the problem's own, more delay, and the corners of a plant-error box.

A scenario is the problem with its plant or delay varied; the controller
keeps the law it was designed with (:meth:`~sea_tune.model.problem.Problem.with_plant_errors`).
Stability-type requirements (stability, passivity, their margins) must hold
in every scenario; the other targets hold on the nominal problem.

``tune.robustness`` (default :data:`ROBUSTNESS_DEFAULT` on the implementation
model) gives the box: every corner of +-robustness in inertia, damping and
stiffness, with the problem's delay n and with n + 1, besides the nominal
plant at both delays. ``tune.scenarios`` gives a grid of its own instead.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import product

from ..design.reference import STABILITY_DELTA as STABILITY_DELTA  # the reference meets it: defined there
from ..errors import ParameterError
from ..model.problem import Problem
from .spec import SCENARIO_KEYS, TuneSpec

#: the default relative model error on the implementation model: +-10 % in inertia, damping and stiffness
ROBUSTNESS_DEFAULT = 0.1
#: the passivity margin of a robust design: this fraction of the reference design's smallest Re Z on the
#: certified band over every scenario (so that the reference meets it by construction)
PASSIVITY_FRACTION = 0.01
#: the plant parameters of the robustness box, in the order of scenario names
BOX_KEYS = ("inertia", "damping", "stiffness")


@dataclass(frozen=True)
class Scenario:
    """One variation of the problem that stability-type requirements must survive.

    Attributes
    ----------
    name : str
        For reports, e.g. ``"delay 2, stiffness -10 %"``; ``"nominal"`` for the problem itself.
    problem : Problem
        The problem with the varied plant and implementation.
    """

    name: str
    problem: Problem


def robustness_of(problem: Problem, spec: TuneSpec) -> float:
    """The relative model error the design must survive: ``tune.robustness``, else the model's default.

    The default is :data:`ROBUSTNESS_DEFAULT` on the implementation model and 0
    on the ideal one (the paper's theory, nominal), or with ``tune.scenarios``
    (which say what to survive themselves).
    """
    if spec.robustness is not None:
        if spec.robustness > 0 and problem.implementation is None:
            raise ParameterError("tune.robustness is tuned and certified on the implementation model only: drop --ideal "
                                 "(or add an [implementation] table), or set tune.robustness = 0")
        return float(spec.robustness)
    return ROBUSTNESS_DEFAULT if problem.implementation is not None and spec.scenarios is None else 0.0


def _box_scenarios(problem: Problem, rob: float) -> list[Scenario]:
    """Nominal at delays n and n + 1, then every corner of the +-``rob`` box at n and at n + 1."""
    n = problem.implementation.delay_samples
    more = replace(problem, implementation=problem.implementation.with_delay(n + 1))
    out = [Scenario("nominal", problem), Scenario(f"delay {n + 1}", more)]
    for base, prefix in ((problem, ""), (more, f"delay {n + 1}, ")):
        for signs in product((-1.0, 1.0), repeat=len(BOX_KEYS)):
            errs = {k: s * rob for k, s in zip(BOX_KEYS, signs)}
            words = ", ".join(f"{k} {100 * e:+g} %" for k, e in errs.items())
            out.append(Scenario(prefix + words, base.with_plant_errors(errs)))
    return out


def scenarios_of(problem: Problem, spec: TuneSpec) -> list[Scenario]:
    """The nominal problem first, then the robustness box's scenarios (:func:`robustness_of`), else every corner of
    ``spec.scenarios`` (see :class:`~sea_tune.tuning.spec.TuneSpec`)."""
    rob = robustness_of(problem, spec)
    if rob > 0:
        return _box_scenarios(problem, rob)
    table = dict(spec.scenarios or {})
    impl = problem.implementation
    if impl is None:
        if "delay_samples" in table:
            raise ParameterError("tune.scenarios.delay_samples needs the implementation model: add an [implementation] table, or drop --ideal")
        if table:  # the ideal path poses and verifies the nominal plant only: refuse rather than certify less than it says
            raise ParameterError(f"tune.scenarios ({', '.join(sorted(table))}) are tuned and certified on the implementation model "
                                 "only: drop --ideal (or add an [implementation] table), or remove tune.scenarios")
    elif "delay_samples" not in table:
        table["delay_samples"] = (impl.delay_samples, impl.delay_samples + 1)  # robust to one more sample
    axes = [(k, sorted(set(table[k]) | ({impl.delay_samples} if k == "delay_samples" else {0.0}))) for k in SCENARIO_KEYS if k in table]
    out = [Scenario("nominal", problem)]
    for corner in product(*[vals for _, vals in axes]):
        setting = dict(zip([k for k, _ in axes], corner))
        if all(setting[k] == (impl.delay_samples if k == "delay_samples" else 0.0) for k in setting):
            continue  # the nominal problem itself
        p = problem
        words = []
        for k, x in setting.items():
            if k == "delay_samples":
                if x != impl.delay_samples:
                    words.append(f"delay {x}")
                p = replace(p, implementation=p.implementation.with_delay(int(x)))
            elif x:
                words.append(f"{k} {100 * x:+g} %")
                p = p.with_plant_errors({k: x})  # the controller's own model stays nominal
        out.append(Scenario(", ".join(words), p))
    return out
