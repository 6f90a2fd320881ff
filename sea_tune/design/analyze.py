"""``sea-tune analyze``: the paper's controllers with their analytic (or reference) gains."""

from __future__ import annotations

from collections.abc import Iterable

from .._validate import within
from ..analysis.step import check_settling_band
from ..analysis.summary import AnalysisResult, summarize
from ..errors import ParameterError, UnattainableTargetError
from ..model.controllers import CONTROLLERS, PAPER_CONTROLLERS, get_controller
from ..model.problem import Problem, load_problem
from .rules import base_controller, closed_loop


def analyze(problem: Problem | str | None = None, controllers: Iterable[str] | None = None, *,
            ideal: bool = False, response: int | None = None, settling_band: float = 0.02) -> AnalysisResult:
    """Analyse controllers on a problem with their analytic (or reference) gains.

    Parameters
    ----------
    problem : Problem, path or None
        None gives the built-in default problem.
    controllers : iterable of str, optional
        Controller names; default the paper's nine. Without a ``[cpid]`` table
        cpid is skipped (reported in ``skipped``) unless named explicitly, in
        which case that is an error.
    ideal : bool
        Analyse the ideal continuous model of the paper's Section 3, ignoring
        the problem's ``[implementation]`` table.
    response : int, optional
        Also tabulate H and Z at this many log-spaced frequencies per controller.
    settling_band : float
        The band of every step response's settling time, a fraction of its final value in (0, 1).

    Raises
    ------
    UnknownControllerError, ParameterError, UnattainableTargetError
    """
    prob = problem if isinstance(problem, Problem) else load_problem(problem)
    if ideal:
        prob = prob.ideal()
    if response is not None:
        if isinstance(response, bool) or not isinstance(response, int) or response < 2:
            raise ParameterError(f"response must be a number of frequencies >= 2, got {response!r}")
        within("response", response, "response_points")
    band = check_settling_band(settling_band)
    explicit = controllers is not None
    names = list(controllers) if explicit else list(PAPER_CONTROLLERS)
    ctrls = [CONTROLLERS.get(n) or get_controller(n) for n in names]
    out, skipped = [], {}
    for c in ctrls:
        if base_controller(c).name == "cpid" and prob.cpid is None:
            msg = "the problem has no [cpid] table with reference gains (KPo, KIo, KDo, KPi, KIi)"
            if explicit:
                raise ParameterError(f"cannot analyse {c.name}: {msg}")
            skipped[c.name] = msg
            continue
        try:
            out.append(summarize(closed_loop(c, prob), prob, response=response, settling_band=band))
        except UnattainableTargetError as exc:
            if explicit:
                raise
            skipped[c.name] = str(exc)
    impl = None if prob.implementation is None else prob.implementation.to_dict()
    return AnalysisResult(problem=prob.name, controllers=out, skipped=skipped, implementation=impl)
