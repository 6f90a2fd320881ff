"""The step-response rows of the NLP: the sampled loop's torque step, symbolic in the controller's coefficients.

The nominal loop's recursion at the samples is the analysis' own
(:func:`~sea_tune.analysis.step_systems.sampled_matrices`: the plant with its
output locked under the zero-order hold, ``Phi`` and ``Gamma`` numeric; the
controller realised in powers of ``w = z - 1`` with CasADi coefficients; the
delay line), run from rest for as many samples as the constraint's time grid
reaches. Between samples the torque is ``y(t_k + s) = Cc Phi(s) x_k + Cc
Gamma(s) m_k``, ``m_k`` the held command, with ``Phi(s)``, ``Gamma(s)``
numeric for each distinct offset ``s`` of the grid. Every row is the ratio
``y(t) / y_ss`` with ``y_ss`` the loop's symbolic DC gain (``H`` at ``z = 1``,
as the frequency rows take it), against the constraint's bound ``c``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ....analysis.step import expm
from ....analysis.step_systems import plant_matrices, sampled_matrices
from ...constraints import Constraint, ConstraintKind
from ...tolerances import TOLERANCES

#: a time within this fraction of a sample of a sample instant is that sample (the grid's rounding)
SNAP = 1e-9


def _split(times: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(k, s)`` with ``t = k T + s``, ``0 <= s < T`` (times at a sample snapped to it)."""
    q = np.asarray(times, float) / period
    k = np.floor(q + SNAP).astype(int)
    s = np.maximum(q - k, 0.0) * period
    return k, s


def _held_coefficients(plant: Any, s: float) -> tuple[np.ndarray, float]:
    """``(Cc Phi(s), Cc Gamma(s))``: the torque ``s`` after a sample from the plant state and the held command."""
    ap, bp = plant_matrices(plant)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = ap, bp
    e = expm(aug * s)
    cc = np.array([plant.stiffness, 0.0])
    return cc @ e[:2, :2], float(cc @ e[:2, 2])


def _to_sx(a: np.ndarray) -> Any:
    """An object array of floats and CasADi scalars as an SX matrix, exact zeros left structural."""
    import casadi as ca

    a = np.atleast_2d(a)
    out = ca.SX(a.shape[0], a.shape[1])
    for (i, j), x in np.ndenumerate(a):
        if not (isinstance(x, (int, float)) and x == 0):
            out[i, j] = x
    return out


def step_response(terms: Any, times: np.ndarray) -> tuple[Any, Any]:
    """``(y, y_ss)``: the nominal loop's torque at ``times`` (s) after a unit step of ``tau_d``, and its final value.

    ``terms`` is the problem's :class:`~.sampled_terms.SampledTerms` (its
    nominal scenario's symbolic delta-basis law).
    """
    import casadi as ca

    p, law, _, _ = terms.scen[0]
    period = p.implementation.period_s
    plant = p.plant
    ap, bp = plant_matrices(plant)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = ap, bp
    e = expm(aug * period)
    phi, gam_vec = e[:2, :2], e[:2, 2]
    sm = sampled_matrices(law, phi.astype(object), gam_vec.astype(object), float(plant.stiffness), 0.0)
    M, v, F = _to_sx(sm.M), _to_sx(sm.v.reshape(-1, 1)), _to_sx(sm.F.reshape(1, -1))
    g = sm.g
    k, s = _split(times, period)
    n_knots = int(k.max()) + 1 if k.size else 1
    x = ca.SX(M.shape[0], 1)
    states, held = [], []
    for _ in range(n_knots):
        states.append(x[:2])
        held.append(ca.mtimes(F, x) + g)
        x = ca.mtimes(M, x) + v
    offsets = {float(si): _held_coefficients(plant, float(si)) for si in np.unique(s)}
    ys = []
    for ki, si in zip(k, s):
        alpha, beta = offsets[float(si)]
        ys.append(ca.dot(ca.DM(alpha), states[ki]) + beta * held[ki])
    dc = terms._fractions(0, ca.DM(terms.point_data(np.zeros(1))), ("H",))["H"]
    return ca.vertcat(*ys), dc[0].re / dc[1].re


def step_row(gi: int, con: Constraint, terms: Any, grids: Mapping[str, np.ndarray], acc: Any, r: Any) -> tuple[Any, float, float, Any]:
    """A step constraint's rows on its time grid: ``(expr, lower, upper, probe)`` as the frequency rows give them.

    Overshoot: ``(y/y_ss)/c - 1 <= -m``; settling: ``(y/y_ss - 1)/c`` in
    ``[-1 + m, 1 - m]`` (``m`` is ``TOLERANCES.step_margin``); rise, exact at its one
    time: ``(y/y_ss)/c - 1 >= grid_strict``.
    """
    import casadi as ca

    strict = TOLERANCES.grid_strict
    inner = max(strict, TOLERANCES.step_margin)  # the sub-grid's inter-sample excess (see Tolerances)
    y, yss = step_response(terms, np.asarray(grids[con.name], float))
    ratio = y / yss
    c = acc.cpar[gi]
    if con.kind is ConstraintKind.STEP_OVERSHOOT:
        return ratio / c - 1.0, -ca.inf, -inner, ratio
    if con.kind is ConstraintKind.STEP_SETTLING:
        return (ratio - 1.0) / c, -1.0 + inner, 1.0 - inner, ratio
    return ratio / c - 1.0, strict, ca.inf, ratio
