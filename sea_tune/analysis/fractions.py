"""The sampled-data loop's closed-loop fractions: H, Z and the noise sensitivities, written once.

Generic in the number type, so that the float responses and the CasADi terms of the tuner
(numpy or CasADi pairs) and the ball-arithmetic proofs (arb series) evaluate the same formulas;
:class:`sea_tune.analysis.sampled.SampledLoop` is their numeric loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["loop_fractions"]

_PATH_OF = {"torque": "t", "motor_velocity": "q", "output_acceleration": "a"}


def loop_fractions(ev: Any, s: Any, hold: Any, z_n: Any, plant: Any, sensors: Sequence[str],
                   which: Sequence[str] = ("H", "Z")) -> dict[str, tuple[Any, Any]]:
    """H, Z and the noise sensitivities of the sampled-data loop as (numerator, denominator) pairs.

    The formulas, written once and generic in the number type: numpy complex
    arrays for the float responses, arb series for the proofs, CasADi pairs
    in the tuner. Numerators and denominators are *entire* functions of
    ``theta = w T`` (polynomials in z and s, the hold, exponentials): no
    division, so nothing cancels near the plant's lightly damped poles.

    Parameters
    ----------
    ev : callable
        ``ev(name)``: the polynomial ``name`` at ``z = exp(jwT)``, for the
        controller's common denominator ``"L"`` and numerators ``"d", "t",
        "q", "a"``, and the zero-order-hold plant's ``"A"`` (``det(zI - Phi)``),
        ``"Nd"`` (deflection) and ``"Nq"`` (motor velocity).
    s : the Laplace variable ``jw``
    hold : the zero-order hold ``(1 - exp(-jwT))/(jwT)``
    z_n : ``z^n`` for the delay
    plant : object with ``inertia, damping, stiffness`` in the number type
    sensors : sensors fed back, for the ``"T:<sensor>"`` keys
    which : which of ``"H"`` and ``"Z"`` to compute

    Notes
    -----
    The held motor torque's fundamental is ``hold * U``, with ``U`` the
    discrete command, which the exact discrete loop fixes (the plant
    discretised with the zero-order hold, ``G_tau = k Nd / A``,
    ``G_q = Nq / A``). With the characteristic polynomial
    ``char = z^n A L + k Nd c_t + Nq c_q`` and ``P = j s^2 + b s + k``::

        H   = k hold c_d A / (P char)
        Z   = k [P (j s + b) char - hold A (k (j s + b) c_t - k c_q + s P c_a)] / (P^2 char)
        T_n = k hold c_n A / (P char)

    This is the exact steady-state fundamental of the continuous spring torque
    under sinusoidal excitation: the images the hold makes are sampled again
    and fold back through ``G``, which the simpler fundamental approximation
    (``G`` replaced by its own fundamental, the plant at ``jw`` times the hold)
    leaves out.
    """
    j, b, k = plant.inertia, plant.damping, plant.stiffness
    L, A = ev("L"), ev("A")
    ct, cq, ca = ev("t"), ev("q"), ev("a")
    char = z_n * A * L + k * ev("Nd") * ct + ev("Nq") * cq
    p = (j * s + b) * s + k
    hA = hold * A
    pc = p * char
    out: dict[str, tuple[Any, Any]] = {}
    if "H" in which:
        out["H"] = (k * hA * ev("d"), pc)
    if "Z" in which:
        js_b = j * s + b
        out["Z"] = (k * (p * js_b * char - hA * (k * js_b * ct - k * cq + s * p * ca)), p * pc)
    for sensor in sensors:
        out[f"T:{sensor}"] = (k * hA * ev(_PATH_OF[sensor]), pc)
    return out
