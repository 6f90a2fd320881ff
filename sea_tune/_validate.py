"""Small validators shared by the dataclasses and the problem-file reader."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any

from .errors import ParameterError


def real(field: str, value: Any, fix: str = "") -> float:
    """Return ``value`` as a finite float, or raise naming ``field``.

    Booleans and strings are rejected even though Python could coerce them.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(
            f"{field} must be a number, got {type(value).__name__} {value!r}"
            + (f"; {fix}" if fix else "")
        )
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{field} must be finite, got {v!r}" + (f"; {fix}" if fix else ""))
    return v


def positive(field: str, value: Any, fix: str = "") -> float:
    """Return ``value`` as a finite float > 0, or raise naming ``field``."""
    v = real(field, value, fix)
    if v <= 0:
        raise ParameterError(
            f"{field} must be positive, got {v!r}" + (f"; {fix}" if fix else "")
        )
    return v


def nonnegative(field: str, value: Any, fix: str = "") -> float:
    """Return ``value`` as a finite float >= 0, or raise naming ``field``."""
    v = real(field, value, fix)
    if v < 0:
        raise ParameterError(
            f"{field} must be non-negative, got {v!r}" + (f"; {fix}" if fix else "")
        )
    return v


def band(field: str, value: Any, *, allow_zero_low: bool = False) -> tuple[float, float]:
    """Return a frequency band ``[low, high]`` in Hz with ``0 <= low < high``."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ParameterError(f"{field} must be a list [low, high] in Hz, got {value!r}")
    lo = (nonnegative if allow_zero_low else positive)(f"{field}[0]", value[0])
    hi = positive(f"{field}[1]", value[1])
    if not lo < hi:
        raise ParameterError(f"{field} must have low < high, got {list(value)!r}")
    return lo, hi
