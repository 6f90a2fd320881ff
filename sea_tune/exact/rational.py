"""Exact rational numbers for the certificates.

GMP rationals (gmpy2) are about 10x faster than :class:`fractions.Fraction`.
Every real number converts exactly: a float to its binary value, an int or a
Fraction to itself. Booleans, complex numbers and non-finite values are
rejected with a :class:`~sea_tune.errors.ParameterError`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

from gmpy2 import mpq as Q

from ..errors import ParameterError

__all__ = ["Q", "QPoly", "exact", "is_exact", "lift", "mpf_to_q", "to_exact"]

_EXACT_TYPE = type(Q(1))
#: an exact polynomial: ascending coefficients, trailing zeros trimmed
QPoly = list[Any]


def is_exact(x: Any) -> bool:
    """True if ``x`` is an exact rational of the type used here."""
    return isinstance(x, _EXACT_TYPE)


def lift(c: float, like: Any) -> Any:
    """The constant ``c`` in the number type of ``like``.

    Exact certification runs the control laws on rationals; mixing in a float
    constant would silently turn the arithmetic back into floating point.
    """
    return Q(c) if is_exact(like) else c


def exact(x: Any, what: str = "value") -> Any:
    """``x`` as an exact rational, without rounding.

    Floats (numpy's too) convert to their exact binary value; ints of any
    size, Fractions and other :class:`numbers.Rational` exactly; other real
    types through ``as_integer_ratio`` (numpy's long double, Decimal).

    Raises
    ------
    ParameterError
        For a bool, a non-real or non-numeric value, NaN or an infinity;
        the message starts with ``what``.
    """
    if type(x) is _EXACT_TYPE:
        return x
    if isinstance(x, float):
        if math.isfinite(x):
            return Q(x)
    elif isinstance(x, bool) or not (hasattr(x, "as_integer_ratio") or isinstance(x, numbers.Rational)):
        # bool is an int to Python, but True as a coefficient is a bug, not a 1
        raise ParameterError(
            f"{what} must be a real number (float, int or Fraction), got {type(x).__name__} {x!r}"
        )
    elif isinstance(x, numbers.Rational):
        return Q(int(x.numerator), int(x.denominator))
    else:
        try:
            return Q(*x.as_integer_ratio())
        except (OverflowError, ValueError):  # inf, nan
            pass
    raise ParameterError(f"{what} is non-finite ({x!r}); it must be a finite number: check the model parameters")


def to_exact(c: Sequence[Any], what: str = "polynomial") -> QPoly:
    """Coefficients as exact rationals (see :func:`exact`), trailing zeros trimmed.

    ``what`` names the polynomial in error messages, with the coefficient's
    index (the power of the variable).
    """
    try:
        items = enumerate(c)
    except TypeError:  # a scalar where a sequence belongs
        raise ParameterError(
            f"{what} must be a sequence of coefficients in ascending powers, got {type(c).__name__} {c!r}"
        ) from None
    out = [x if type(x) is _EXACT_TYPE else exact(x, f"{what} coefficient {i}") for i, x in items]
    while len(out) > 1 and out[-1] == 0:
        out.pop()
    return out


def mpf_to_q(x: Any) -> Any:
    """An mpmath number as the exact rational of its binary value."""
    import mpmath

    sign, man, exp, _ = mpmath.mpf(x)._mpf_  # man_exp would drop the sign
    q = Q(int(man)) * (Q(2) ** exp if exp >= 0 else 1 / Q(2) ** (-exp))
    return -q if sign else q
