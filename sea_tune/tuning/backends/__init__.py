"""The backend registry: every solver the tuner can use, and what each accepts.

Backends declare their capabilities as class attributes (:mod:`.base`); the
choices below are derived from them, as cvxpy's
``reductions/solvers/defines.py`` does. Building the registry imports no
solver library: casadi and cvxpy are imported inside the backends' methods.
"""

from __future__ import annotations

from ...errors import ParameterError
from ..formulation import Resolved
from .base import Backend, BackendResult, Session
from .clarabel import ClarabelAlpha, ClarabelCpidOuter, poses_everything, unposed
from .ipopt import IpoptNLP

#: Every backend by name.
BACKENDS: dict[str, Backend] = {b.name: b for b in (IpoptNLP(), ClarabelAlpha(), ClarabelCpidOuter())}
#: The values of ``tune.method``: "auto" and every backend family.
METHODS: tuple[str, ...] = ("auto", *dict.fromkeys(b.method for b in BACKENDS.values()))


def choose(r: Resolved) -> list[Backend]:
    """The backend, or chain of backends, that ``r.spec.method`` selects for ``r``.

    ``"auto"`` takes a convex backend that solves the problem on its own
    where one applies (an add-on's alpha), and the NLP elsewhere. A family
    name takes its backends that apply; one that only polishes a feasible
    answer (the cascaded PID's outer gains) runs after the NLP.

    Raises
    ------
    ParameterError
        No backend of the requested family applies.
    """
    method = r.spec.method
    # the one place a backend's model is checked: the convex formulations are convex on the ideal model only
    posed = [b for b in BACKENDS.values() if r.model in b.models]
    applicable = [b for b in posed if b.applies(r)]
    if method == "auto":
        standalone = [b for b in applicable if b.method != "nlp" and not b.needs_start]
        return standalone[:1] or [b for b in applicable if b.method == "nlp"][:1]
    family = [b for b in applicable if b.method == method]
    if not family:
        if method == "convex" and not poses_everything(r):
            raise ParameterError(f'tune.method = "convex" poses {unposed(r)}; use method "nlp" or "auto", or drop them')
        if not any(b.method == method for b in posed):
            models = sorted({m for b in BACKENDS.values() if b.method == method for m in b.models})
            raise ParameterError(
                f'tune.method = "{method}" applies to the {" and ".join(models)} model only (on the sampled loop passivity is not '
                'convex in the gains); use method "nlp" or "auto", or --ideal'
            )
        raise ParameterError(
            'tune.method = "convex" applies to an add-on\'s alpha alone (tune.free = ["alpha"]) '
            "and to the cascaded PID's outer gains; use method \"nlp\" or \"auto\" for "
            f"{r.controller.name} with free gains {r.free}"
            if method == "convex"
            else f"tune.method = {method!r} does not apply to {r.controller.name} with free gains {r.free}"
        )
    standalone = [b for b in family if not b.needs_start]
    if standalone:
        return standalone[:1]
    starter = [b for b in applicable if b.method == "nlp"][:1]
    return starter + family[:1]


__all__ = ["BACKENDS", "METHODS", "Backend", "BackendResult", "Session", "choose"]
