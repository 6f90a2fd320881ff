"""The problem file as every subcommand reads it: one loader, so one set of rules for every key."""

from __future__ import annotations

from typing import Any


def load(path: str | None, *, ideal: bool = False) -> tuple[Any, Any]:
    """Read and validate a problem file and its ``[tune]`` table, the same way for every command.

    ``analyze`` does not tune, yet a ``[tune]`` table it accepted and
    ``solve`` rejected would be the same file judged twice. The rules of
    ``[tune]`` that depend on the controller being tuned (which gains it can
    free or bound, which sensors it uses) are left to ``solve``, which names
    the controller.

    Parameters
    ----------
    path : str or None
        TOML problem file; None for the built-in default problem.
    ideal : bool
        ``--ideal``: the problem on the paper's continuous model (its
        ``[implementation]`` table ignored).

    Returns
    -------
    (Problem, TuneSpec)
    """
    from ..model.problem import load_problem
    from ..tuning.spec import spec_from_problem  # light: no solver is imported

    prob = load_problem(path)
    spec = spec_from_problem(prob)
    return (prob.ideal() if ideal else prob), spec


def read_gains(path: str, controller: Any) -> Any:
    """The ``--gains FILE.json`` of ``simulate`` and ``export``: a JSON object of gains, or a ``solve`` result.

    Parameters
    ----------
    path : str
        JSON file: ``{name: value}`` (every gain of the controller; MRAC's
        ``rho``, ``sigma``, ``b_hat`` and ``c_hat`` may be left out), or the
        document ``sea-tune solve --out`` writes (its ``"gains"`` object).
    controller : Controller

    Raises
    ------
    ParameterError
        Unreadable or invalid JSON, not an object, unknown or missing gains.
    """
    import json

    from .._io import read_user_text
    from ..errors import ParameterError

    try:
        doc = json.loads(read_user_text(path, "gains file"))
    except json.JSONDecodeError as exc:
        raise ParameterError(f"gains file {path} is not valid JSON: {exc}") from None
    if isinstance(doc, dict) and isinstance(doc.get("gains"), dict):
        doc = doc["gains"]  # a sea-tune solve result
    if not isinstance(doc, dict):
        raise ParameterError(f"gains file {path} must hold a JSON object of gains, e.g. {{\"KP\": 2.7, \"KD\": 0.095}}")
    return controller.gains_from_dict(doc)
