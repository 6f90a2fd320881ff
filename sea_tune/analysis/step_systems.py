"""Each model's step response as a :class:`~sea_tune.analysis.step.StepSystem`, built from its control law.

* :func:`ideal_system`: the continuous closed loop ``H = h_num / h_den`` (from
  :func:`~sea_tune.model.controllers.closed_loop_polys`, which interconnects
  the law with the plant) in controllable canonical form, in a time scale
  where its coefficients are balanced; the knots are its exact
  discretisation under the constant step.
* :func:`sampled_system`: the implementation model. At the samples, the plant
  with its output locked discretised with the zero-order hold (``Phi``,
  ``Gamma``), the controller realised from its law in powers of ``w = z - 1``
  (the well-conditioned basis: ``x_{k+1} = x_k + A_w x_k + B_w e_k``), and the
  delay line; between samples, the plant under the held, delayed command.

:func:`sampled_matrices` is generic in the number type (numpy arrays of floats,
or of exact rationals or arb balls for :mod:`sea_tune.analysis.step_proof`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exact.rational import Q
from ..model.implementation import DiscreteLaw
from ..model.plant import Plant
from .step import MAX_KNOTS, StepSystem, expm

__all__ = ["SampledMatrices", "StepParts", "canonical_form", "ideal_parts", "ideal_system", "plant_matrices", "sampled_matrices",
           "sampled_parts", "sampled_system"]

#: knots the ideal loop's horizon aims at (its knot spacing is free: the recursion is exact)
IDEAL_KNOTS = 4000


def _scale(den: Sequence[float]) -> float:
    """The time scale that balances ``den``'s coefficients: the geometric mean of its roots' magnitudes, rad/s."""
    n = len(den) - 1
    return abs(den[0] / den[-1]) ** (1.0 / n) if n > 0 and den[0] != 0 else 1.0


def canonical_form(num: Sequence[Any], den: Sequence[Any], w0: Any, zero: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
    """``(Ac, Bc, Cc, Dc)`` of ``num(s)/den(s)`` (ascending): controllable canonical form in ``sigma = s / w0``, in t.

    Generic in the number type (floats, or exact rationals with an exact ``w0``).
    """
    n = len(den) - 1
    lead = den[-1] * w0**n
    d = [c * w0**i / lead for i, c in enumerate(den)]  # monic in sigma
    nm = [zero] * (n + 1)
    for i, c in enumerate(list(num)[: n + 1]):
        nm[i] = c * w0**i / lead
    dd = nm[n]
    a = np.full((n, n), zero, dtype=object)
    for i in range(n - 1):
        a[i, i + 1] = zero + 1
    b = np.full(n, zero, dtype=object)
    if n:
        a[-1, :] = [-x for x in d[:n]]
        b[-1] = zero + 1
    return a * w0, b * w0, np.array([nm[i] - dd * d[i] for i in range(n)], dtype=object), dd  # d/dt = w0 d/d(w0 t)


def _trim(p: Sequence[Any]) -> list[Any]:
    out = list(p)
    while len(out) > 1 and out[-1] == 0:
        out.pop()
    return out


def ideal_system(h_num: Sequence[float], h_den: Sequence[float], dc_gain: float) -> StepSystem:
    """The continuous loop ``h_num(s) / h_den(s)`` (ascending) under a unit step, exact between knots."""
    den = _trim([float(c) for c in h_den])
    n = len(den) - 1
    ac, bc, cc, dc = (np.asarray(x, float) for x in canonical_form([float(c) for c in h_num], den, _scale(den), 0.0))
    poles = np.linalg.eigvals(ac) if n else np.zeros(0)
    slow = float(np.min(-poles.real)) if n else 1.0
    fast = float(np.max(np.abs(poles))) if n else 1.0
    t_end = math.log(1e10) / slow if slow > 0 else 1.0
    h = max(t_end / (MAX_KNOTS // 2), min(t_end / IDEAL_KNOTS, 1.0 / fast))
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = ac, bc
    e = expm(aug * h)
    return StepSystem(M=e[:n, :n], v=e[:n, n], Ac=ac, Bc=bc, Cc=cc, Dc=float(dc), P=np.eye(n), F=np.zeros(n),
                      g=1.0, h=h, dc_gain=dc_gain)


@dataclass(frozen=True, eq=False)
class StepParts:
    """A :class:`~sea_tune.analysis.step.StepSystem` in exact rationals, in the float one's coordinates (for proofs).

    ``Ac``, ``Bc``, ``Cc`` (object arrays), ``Dc`` and the knot spacing ``h`` are exact; the knots'
    recursion needs ``Phi = exp(Ac h)`` and ``Gamma``, which :meth:`assemble` takes in any number type.
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: Any
    P: np.ndarray
    h: Any
    law: DiscreteLaw | None
    stiffness: Any

    def assemble(self, phi: np.ndarray, gam: np.ndarray, zero: Any, conv: Any = None) -> SampledMatrices:
        """``M, v, F, g`` from ``Phi``, ``Gamma`` (arrays of ``zero``'s type; ``conv`` maps an exact rational to it)."""
        if self.law is None:  # the ideal loop: the whole loop is the continuous part, its input the step
            n = phi.shape[0]
            return SampledMatrices(phi, gam, np.full(n, zero, dtype=object), zero + 1)
        conv = conv if conv is not None else type(zero)
        law = DiscreteLaw(self.law.period_s, self.law.delay_samples, self.law.paths, [conv(c) for c in self.law.den],
                          {k: [conv(c) for c in v] for k, v in self.law.nums.items()})
        return sampled_matrices(law, phi, gam, conv(self.stiffness), zero)


def ideal_parts(h_num: Sequence[Any], h_den: Sequence[Any], sys: StepSystem) -> StepParts:
    """:func:`ideal_system`'s realisation in exact rationals (``h_num``, ``h_den`` exact), at ``sys``'s scale and knots."""
    den = _trim(h_den)
    w0 = Q(_scale([float(c) for c in den]))
    ac, bc, cc, dc = canonical_form(list(h_num), den, w0, Q(0))
    return StepParts(ac, bc, cc, dc, np.eye(len(den) - 1), Q(sys.h), None, None)


def sampled_parts(law: DiscreteLaw, plant: Plant) -> StepParts:
    """:func:`sampled_system` in exact rationals: ``law`` the exact delta-basis law, the plant's exact parameters."""
    j, b, k = Q(plant.inertia), Q(plant.damping), Q(plant.stiffness)
    zero = Q(0)
    ac = np.array([[zero, Q(1)], [-k / j, -b / j]], dtype=object)
    n = 2 + (len(_trim(law.den)) - 1) + law.delay_samples
    p = np.zeros((2, n))
    p[0, 0] = p[1, 1] = 1.0
    return StepParts(ac, np.array([zero, 1 / j], dtype=object), np.array([k, zero], dtype=object), zero, p,
                     Q(law.period_s), law, k)


def plant_matrices(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the plant with its output locked: state ``(q - theta, q_dot)``, input the motor torque."""
    j, b, k = plant.inertia, plant.damping, plant.stiffness
    return np.array([[0.0, 1.0], [-k / j, -b / j]]), np.array([0.0, 1.0 / j])


@dataclass(frozen=True, eq=False)
class SampledMatrices:
    """The sampled loop at the samples: ``X_{k+1} = M X_k + v``, the held command ``m_k = F X_k + g``.

    ``X = (q - theta, q_dot, controller states..., u_{k-1}, ..., u_{k-n})``.
    """

    M: np.ndarray
    v: np.ndarray
    F: np.ndarray
    g: Any


def _realise(law: DiscreteLaw, zero: Any) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    """The controller in observable canonical form in ``w = z - 1``: ``A_w``, and ``B_w`` and ``D`` per path."""
    den = list(law.den)
    while len(den) > 1 and den[-1] == 0:
        den.pop()
    lead = den[-1]
    ell = [c / lead for c in den]
    n = len(ell) - 1
    a = np.full((n, n), zero, dtype=object)
    for i in range(n):
        a[i, 0] = -ell[n - 1 - i]
        if i + 1 < n:
            a[i, i + 1] = zero + 1
    bs, ds = {}, {}
    for name in ("d", "t", "q"):
        num = [c / lead for c in law.nums[name]] + [zero] * (n + 1)
        dd = num[n]
        rem = [num[i] - dd * ell[i] for i in range(n)]
        bs[name] = np.array([rem[n - 1 - i] for i in range(n)], dtype=object)
        ds[name] = dd
    return a, bs, ds


def sampled_matrices(law: DiscreteLaw, phi: np.ndarray, gam: np.ndarray, k: Any, zero: Any = 0.0) -> SampledMatrices:
    """The sampled loop's recursion from its delta-basis law and the ZOH plant (``Phi``, ``Gamma``).

    Generic in the number type of ``law``, ``phi``, ``gam``, ``k`` and ``zero`` (its 0).
    The law is ``u = (c_d tau_d - c_t tau_k - c_q q_dot) / L`` (:class:`~sea_tune.model.implementation.Paths`),
    with ``tau_d = 1``, ``tau_k = k (q - theta)`` and the output locked (no acceleration).
    """
    a, bs, ds = _realise(law, zero)
    nc, nd = a.shape[0], law.delay_samples
    n = 2 + nc + nd
    one = zero + 1
    c0, d0 = 2, 2 + nc
    fu = np.full(n, zero, dtype=object)  # u_k = fu . X + ds["d"]
    fu[0], fu[1] = -ds["t"] * k, -ds["q"]
    if nc:
        fu[c0] = one
    if nd:
        fm = np.full(n, zero, dtype=object)
        fm[d0 + nd - 1] = one
        gm = zero
    else:
        fm, gm = fu, ds["d"]
    m = np.full((n, n), zero, dtype=object)
    v = np.full(n, zero, dtype=object)
    m[:2, :2] = phi
    m[:2, :] += np.outer(gam, fm)
    v[:2] = gam * gm
    if nc:
        m[c0:d0, c0:d0] = a + np.eye(nc, dtype=object) * one
        m[c0:d0, 0] += -bs["t"] * k
        m[c0:d0, 1] += -bs["q"]
        v[c0:d0] = bs["d"]
    if nd:
        m[d0, :] = fu
        v[d0] = ds["d"]
        for i in range(1, nd):
            m[d0 + i, d0 + i - 1] = one
    return SampledMatrices(m, v, fm, gm)


def sampled_system(law: DiscreteLaw, plant: Plant, dc_gain: float) -> StepSystem:
    """The implementation model's step response: recursion at the samples, the plant's exact response between."""
    ap, bp = plant_matrices(plant)
    T = float(law.period_s)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = ap, bp
    e = expm(aug * T)
    flaw = DiscreteLaw(T, law.delay_samples, law.paths, [float(c) for c in law.den],
                       {kk: [float(c) for c in vv] for kk, vv in law.nums.items()})
    sm = sampled_matrices(flaw, e[:2, :2], e[:2, 2], float(plant.stiffness))
    n = sm.M.shape[0]
    p = np.zeros((2, n))
    p[0, 0] = p[1, 1] = 1.0
    return StepSystem(M=sm.M.astype(float), v=sm.v.astype(float), Ac=ap, Bc=bp, Cc=np.array([plant.stiffness, 0.0]),
                      Dc=0.0, P=p, F=sm.F.astype(float), g=float(sm.g), h=T, dc_gain=dc_gain)
