"""Gains given as a JSON document: ``{name: value}`` or a ``sea-tune solve`` result, checked as strictly as a problem file.

The command line's ``--gains FILE.json`` and the tuning service's ``gains`` option both read them here.
"""

from __future__ import annotations

from typing import Any

#: gain names that are frequencies (Hz), and damping ratios, rather than plain gains
_FREQUENCY_GAINS = ("filter_hz", "inner_filter_hz", "reference_hz")
_RATIO_GAINS = ("reference_damping",)


def gains_from_doc(doc: Any, controller: Any, problem: Any = None, where: str = "gains") -> tuple[Any, str | None]:
    """``(gains, status)``: the gains of a parsed JSON document, and the ``status`` of a ``solve`` result (None for
    plain gains), for the caller to refuse or warn about.

    Parameters
    ----------
    doc : object
        ``{name: value}`` (every gain of the controller; MRAC's ``rho``,
        ``sigma``, ``b_hat`` and ``c_hat`` may be left out), or the document
        ``sea-tune solve --out`` writes (its ``"gains"`` object).
    controller : Controller
        The controller the gains are for.
    problem : Problem, optional
        With an ``[implementation]``, frequencies must lie below its Nyquist
        frequency.
    where : str
        What the messages call the document (``"gains file FILE"``).

    Returns
    -------
    (Gains, str or None)

    Raises
    ------
    ParameterError
        Not an object; unknown or missing gains; a solve result of another
        controller, or one without gains; a value that is not finite, of the
        wrong sign, out of ``LIMITS`` or, for a filter or reference
        frequency, at or above the Nyquist frequency.
    """
    from ..errors import ParameterError

    status = None
    if isinstance(doc, dict) and ("gains" in doc or "status" in doc):  # a solve result, or {"gains": {...}}
        status = doc.get("status")
        doc = _solve_result_gains(doc, where, controller)
    if not isinstance(doc, dict):
        raise ParameterError(f"{where} must hold a JSON object of gains, e.g. {{\"KP\": 2.7, \"KD\": 0.095}}")
    try:
        gains = controller.gains_from_dict(doc)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    nyquist = None if problem is None or problem.implementation is None else problem.implementation.nyquist_hz
    for key, x in gains.as_dict().items():
        _check_gain(where, key, x, nyquist)
    return gains, (None if status is None else str(status))


def _solve_result_gains(doc: dict[str, Any], where: str, controller: Any) -> Any:
    """The gains object of a ``solve --out`` result, after checking its controller (its status is the caller's)."""
    from ..errors import ParameterError, UnknownControllerError
    from .controllers import get_controller

    name = doc.get("name", doc.get("controller"))
    try:
        theirs = get_controller(name).name if isinstance(name, str) else None
    except UnknownControllerError:
        theirs = None
    if name is not None and theirs != controller.name:
        raise ParameterError(f"{where} is a solve result for controller {name!r}, not {controller.name!r}; "
                             f"pass --controller {name} or the result of solve --controller {controller.name}")
    if not isinstance(doc.get("gains"), dict):
        raise ParameterError(f"{where} is a solve result with status {doc.get('status')!r} and no gains; "
                             "solve again, or give a JSON object of gains")
    return doc["gains"]


def _check_gain(where: str, key: str, x: float, nyquist: float | None) -> None:
    """One gain's range: a frequency in ``LIMITS["frequency"]`` and below Nyquist; any other within ``LIMITS["gain"]``."""
    from .._validate import positive, within
    from ..errors import ParameterError

    field = f"{where}: {key}"
    if key in _FREQUENCY_GAINS:
        positive(field, x, limit="frequency")
        if nyquist is not None and x >= nyquist:
            raise ParameterError(f"{field} = {x:g} Hz is at or above the Nyquist frequency {nyquist:g} Hz of the "
                                 "problem's [implementation]; give a frequency below it")
    elif key in _RATIO_GAINS:
        positive(field, x, limit="damping_ratio")
    elif x != 0 and key not in ("alpha", "inner_alpha"):  # alpha is checked in [0, 1] by its type
        within(f"|{key}| in {where}", abs(x), "gain")
