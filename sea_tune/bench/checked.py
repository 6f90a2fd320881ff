"""A problem as every command reads it: every table checked, ``[tune]`` and ``[bench]`` included, before any work.

One reader for the command line and the tuning service, so that a problem one of them accepts the other
accepts too, with the same messages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def read_checked(path: str | Path | None = None, *, text: str | None = None, where: str = "problem",
                 ideal: bool = False) -> tuple[Any, Any]:
    """Read and validate the whole problem, ``[tune]`` and ``[bench]`` included, the same way for every command.

    ``analyze`` does not tune and ``solve`` does not simulate, yet a table one
    command accepted and another rejected would be the same file judged
    twice: every command checks every table here, before any work. The
    scenarios of ``[tune]`` are built too, so that a plant error that takes
    a scenario's plant out of range is found by every command. The rules of
    ``[tune]`` that depend on the controller being tuned (which gains it can
    free or bound, which sensors it uses) are left to ``solve``, which names
    the controller.

    Parameters
    ----------
    path : str or Path, optional
        TOML problem file; None (and no ``text``) for the built-in default problem.
    text : str, optional
        The problem file's text instead of a path (an uploaded problem), called ``where`` in the messages.
    where : str
        With ``text``: its name in the messages.
    ideal : bool
        ``--ideal``: the problem on the paper's continuous model (its
        ``[implementation]`` table ignored).

    Returns
    -------
    (Problem, TuneSpec)

    Raises
    ------
    ProblemFileError, ParameterError
        The file's first fault, in one line.
    """
    from ..model.problem import load_problem, problem_from_text
    from ..tuning.spec import spec_from_problem  # light: no solver is imported
    from .plant import BenchSettings  # light: the simulator's kernel is imported when a run starts

    prob = problem_from_text(text, where) if text is not None else load_problem(path)
    spec = spec_from_problem(prob)
    BenchSettings.from_problem(prob)
    if spec.scenarios:  # each corner's plant and delay validated as solve builds them
        from ..tuning.scenarios import scenarios_of

        scenarios_of(prob, spec)
    return (prob.ideal() if ideal else prob), spec
