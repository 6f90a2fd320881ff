"""The ``--gains FILE.json`` of every command, read and checked by one set of rules.

A gains file is a JSON object ``{name: value}`` of one controller's gains, or
the document ``sea-tune solve --out`` writes (its ``"gains"`` object, its
``"name"`` the controller it tuned and its ``"status"``). :func:`read_gains_file`
refuses a solve result of another controller, range-checks every value
(:func:`check_gain_values`) and reports a result that was not certified, for
the caller to refuse or warn about.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from numbers import Real
from typing import Any

from .. import _validate as v
from .._io import comment_text, read_user_text
from ..errors import ParameterError
from .gains import Gains
from .implementation import Implementation

__all__ = ["GainsFile", "check_gain_values", "read_gains_file"]

#: gains that are frequencies, Hz: below the Nyquist frequency of the implementation
FREQUENCY_KEYS = ("filter_hz", "reference_hz")


@dataclass(frozen=True)
class GainsFile:
    """A gains file as read.

    Attributes
    ----------
    gains : Gains
    solve_status : str or None
        The ``status`` of a ``sea-tune solve`` result (None for a plain object of gains).
    """

    gains: Gains
    solve_status: str | None = None

    @property
    def certified(self) -> bool:
        """False for a solve result whose status is not ``optimal`` (e.g. written with ``--out-always``)."""
        return self.solve_status in (None, "optimal")


def check_gain_values(where: str, values: dict[str, Any], impl: Implementation | None = None) -> None:
    """Each value a finite number within ``LIMITS["gain"]`` (0 allowed); frequency gains below Nyquist.

    Raises
    ------
    ParameterError
        Naming ``where``, the key and the fix.
    """
    lim = v.LIMITS["gain"]
    for key, x in values.items():
        name = f"{where}: {comment_text(key, 40)}"
        if isinstance(x, bool) or not isinstance(x, Real):
            raise ParameterError(f"{name} must be a number, got {type(x).__name__}")
        val = v.real(name, x)
        if val != 0 and not lim.low <= abs(val) <= lim.high:
            raise ParameterError(f"{name} = {val:g} is outside the supported {lim.what} magnitude {lim.text()} "
                                 "(limit 'gain' of sea_tune._validate.LIMITS); give a physical value")
        if key.split("inner_")[-1] in FREQUENCY_KEYS:
            v.positive(name, val, limit="frequency")
            if impl is not None and val >= impl.nyquist_hz:
                raise ParameterError(f"{name} = {val:g} Hz is not below the Nyquist frequency {impl.nyquist_hz:g} Hz "
                                     "(implementation.sample_hz / 2); lower it")


def read_gains_file(path: str, controller: Any, impl: Implementation | None = None) -> GainsFile:
    """Read ``path`` as ``controller``'s gains (see the module docstring).

    Parameters
    ----------
    path : str
        JSON file.
    controller : Controller
    impl : Implementation, optional
        For the Nyquist check of frequency gains (``filter_hz``, ``reference_hz``).

    Raises
    ------
    ParameterError
        Unreadable or invalid JSON, not an object, a solve result of another
        controller, unknown or missing gains, a value out of range.
    """
    try:
        doc = json.loads(read_user_text(path, "gains file"))
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, a 5000-digit integer, deep nesting
        raise ParameterError(f"gains file {path} is not valid JSON: {str(exc)[:120]}") from None
    status = None
    if isinstance(doc, dict) and isinstance(doc.get("gains"), dict):  # a sea-tune solve result
        name = doc.get("name")
        if isinstance(name, str) and name != controller.name:
            raise ParameterError(
                f"gains file {path} is a sea-tune solve result for {comment_text(name, 40)}, not {controller.name}; "
                f"export it with --controller {comment_text(name, 40)}, or solve {controller.name}")
        status = doc.get("status")
        status = comment_text(status, 40) if status is not None else None  # {"gains": ...} alone is a plain wrapper
        doc = doc["gains"]
    if not isinstance(doc, dict):
        raise ParameterError(f"gains file {path} must hold a JSON object of gains, e.g. {{\"KP\": 2.7, \"KD\": 0.095}}")
    check_gain_values(f"gains file {path}", doc, impl)
    return GainsFile(controller.gains_from_dict(doc), status)
