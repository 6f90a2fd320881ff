"""The plant discretised with the zero-order hold, and the discrete loop's characteristic polynomial.

The plant is the actuator with its output locked, seen from the held motor
torque to the samples of the spring deflection and the motor velocity. Its
matrix exponential is computed to 50 digits by mpmath and then taken as exact
rationals; that rounding is the only inexact step of the exact discrete-time
stability test (:func:`sea_tune.exact.discrete.schur_stable`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from ..exact.discrete import delta_power
from ..exact.poly import Poly, padd, pmul, pscale, pshift, taylor_shift
from ..exact.rational import Q, mpf_to_q
from .implementation import DiscreteLaw
from .plant import Plant

__all__ = ["discrete_char_poly", "zoh_plant", "zoh_plant_delta"]


def zoh_plant(plant: Plant, T: Any, *, exact: bool) -> tuple[Poly, Poly, Poly]:
    """The plant discretised with the zero-order hold, from the held motor torque to the samples.

    With the output locked, the state ``(q - theta, q_dot)`` obeys
    ``x' = A x + B tau_m``; over one period ``x_{k+1} = Phi x_k + Gamma u_k``
    with ``Phi = exp(A T)`` (mpmath, 50 digits) and
    ``Gamma = int_0^T exp(A t) dt B = A^-1 (Phi - I) B``, computed from the
    rounded ``Phi`` so that the hold's DC identities are exact.

    Parameters
    ----------
    plant : Plant
    T : float or exact rational
        Sample period, s.
    exact : bool
        Return exact rationals (``T`` taken as given), else floats.

    Returns
    -------
    A, N_delta, N_qdot : list
        Ascending coefficients in z of ``det(zI - Phi)`` and of the numerators
        of the spring deflection ``q - theta`` (so ``tau_k = k N_delta / A``)
        and of the motor velocity. Cached: the plant is the same for every
        gain tried.
    """
    return _zoh_cached(float(plant.inertia), float(plant.damping), float(plant.stiffness), T if exact else float(T), exact)


@lru_cache(maxsize=256)
def _zoh_cached(j0: float, b0: float, k0: float, T: Any, exact: bool) -> tuple[Poly, Poly, Poly]:
    """:func:`zoh_plant` on plain numbers (inertia kg m^2, damping N m s/rad, stiffness N m/rad, period s)."""
    import mpmath

    with mpmath.workdps(50):
        j, b, k = (mpmath.mpf(x) for x in (j0, b0, k0))
        t = mpmath.mpf(T.numerator) / mpmath.mpf(T.denominator) if hasattr(T, "numerator") else mpmath.mpf(float(T))
        e = mpmath.expm(mpmath.matrix([[0, 1], [-k / j, -b / j]]) * t)
        p11, p12, p21, p22 = (mpf_to_q(e[i, jj]) for i, jj in ((0, 0), (0, 1), (1, 0), (1, 1)))
    # Gamma = A^-1 (Phi - I) B, computed exactly from the rounded Phi, so that the hold's structural
    # identities are exact: the DC gain k Nd(1) = A(1), and Nq(1) = 0 (A^-1 B = [-1/k, 0])
    kk = Q(k0)
    g1 = -((p11 - 1) / kk)  # (Phi - I) [-1/k, 0]^T  (B = [0, 1/j])
    g2 = -(p21 / kk)
    a = [p11 * p22 - p12 * p21, -(p11 + p22), Q(1)]
    n_delta = [-p22 * g1 + p12 * g2, g1]  # [1, 0] adj(zI - Phi) Gamma
    n_qdot = [p21 * g1 - p11 * g2, g2]  # [0, 1] adj(zI - Phi) Gamma
    if not exact:
        a, n_delta, n_qdot = ([float(c) for c in v] for v in (a, n_delta, n_qdot))
    return a, n_delta, n_qdot


@lru_cache(maxsize=256)
def _zoh_delta_cached(j0: float, b0: float, k0: float, T: float) -> tuple[Poly, Poly, Poly]:
    exact = _zoh_cached(j0, b0, k0, T, True)
    return tuple([float(c) for c in taylor_shift(v)] for v in exact)  # type: ignore[return-value]


def zoh_plant_delta(plant: Plant, T: float) -> tuple[Poly, Poly, Poly]:
    """:func:`zoh_plant` in powers of ``w = z - 1``, shifted exactly and then rounded (floats).

    The plant's poles sit near ``z = 1``; its coefficients in z cancel there,
    these do not.
    """
    return _zoh_delta_cached(float(plant.inertia), float(plant.damping), float(plant.stiffness), float(T))


def discrete_char_poly(law: DiscreteLaw, zoh: tuple[Poly, Poly, Poly], k: Any, delay_samples: int | None = None,
                       *, delta: bool = False) -> Poly:
    """Characteristic polynomial ``z^n A L + k N_delta N_t + N_qdot N_q`` of a discrete law on the ZOH plant.

    The discrete counterpart of :func:`sea_tune.model.controllers.char_poly`.
    Generic in the coefficient type (floats, exact rationals, CasADi
    symbols); not trimmed.

    Parameters
    ----------
    law : DiscreteLaw
        The controller: its common denominator ``L`` and numerators ``N_t``, ``N_q``.
    zoh : (list, list, list)
        ``(A, N_delta, N_qdot)`` of :func:`zoh_plant` (in z), or of
        :func:`zoh_plant_delta` with ``delta=True``.
    k : float or exact rational
        Spring stiffness, N m/rad.
    delay_samples : int, optional
        Whole samples of delay ``n``; default the law's.
    delta : bool
        The polynomials are in ``w = z - 1``, so ``z^n`` is ``(1 + w)^n``.
    """
    a, nd, nq = zoh
    n = law.delay_samples if delay_samples is None else delay_samples
    open_loop = pmul(pmul(a, law.den), delta_power(n)) if delta else pshift(pmul(a, law.den), n)
    return padd(open_loop, padd(pscale(pmul(nd, law.nums["t"]), k), pmul(nq, law.nums["q"])))
