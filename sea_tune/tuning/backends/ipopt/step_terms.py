"""The step-response rows of the NLP: the torque step of either model's loop, symbolic in the controller's coefficients.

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

The ideal loop's step (:func:`ideal_step_response`) is the analysis' construction
too (:func:`~sea_tune.analysis.step_systems.ideal_system`): ``H`` in controllable
canonical form, symbolic, discretised exactly under the constant step at the
constraint's knot spacing, ``[Phi Gamma] = exp([[A, B], [0, 0]] h)`` by
scaling and squaring a Taylor series (:func:`expm_sx`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ....analysis.step import expm
from ....analysis.step_systems import canonical_form, plant_matrices, sampled_matrices
from ...constraints import Constraint, ConstraintKind
from ...tolerances import TOLERANCES

#: a time within this fraction of a sample of a sample instant is that sample (the grid's rounding)
SNAP = 1e-9
#: Taylor terms of :func:`expm_sx`, and the 1-norm its scaled argument has at the reference design: the default
#: gain bounds allow 100x per gain, and a hundredfold norm leaves the truncation at 0.78^15 / 15! = 2e-14
#: (four squarings more than a norm of 1/8 would take; each is one product, the terms cost fourteen)
TAYLOR_TERMS = 14
TAYLOR_NORM = 2.0**-7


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


def expm_sx(a: Any, squarings: int) -> Any:
    """``exp(a)`` of a CasADi SX matrix: the Taylor series of ``a / 2^squarings``, squared back."""
    import casadi as ca

    x = a / float(2**squarings)
    n = a.shape[0]
    out, term = ca.SX.eye(n), ca.SX.eye(n)
    for i in range(1, TAYLOR_TERMS + 1):
        term = ca.mtimes(term, x) / float(i)
        out = out + term
    for _ in range(squarings):
        out = ca.mtimes(out, out)
    return out


def _trim_sx(p: list[Any]) -> list[Any]:
    """Drop structurally zero leading coefficients (ascending lists: the top)."""
    import casadi as ca

    out = list(p)
    while len(out) > 1 and ca.SX(out[-1]).is_zero():
        out.pop()
    return out


def _augmented(num: list[Any], den: list[Any], w0: float) -> Any:
    """``[[A, B], [0, 0]]`` of ``num / den`` in :func:`~sea_tune.analysis.step_systems.canonical_form` form, and ``(C, D)``."""
    import casadi as ca

    ac, bc, cc, dc = canonical_form(num, den, w0, 0.0)
    n = len(den) - 1
    aug = np.zeros((n + 1, n + 1), dtype=object)
    aug[:n, :n], aug[:n, n] = ac, bc
    return _to_sx(aug), _to_sx(np.asarray(cc, dtype=object).reshape(-1, 1)) if n else ca.SX(0, 1), dc


def ideal_step_response(terms: Any, times: np.ndarray, knot_s: float) -> tuple[Any, Any]:
    """``(y, y_ss)`` of the ideal loop ``H = h_num / h_den`` (``terms`` a :class:`~.terms.PolyTerms`) at ``times`` (s).

    Knots every ``knot_s``: ``x_{k+1} = Phi x_k + Gamma``, ``y = C x + D``; a time
    between knots takes its offset's own ``exp``. The number of squarings is set
    from the reference design's matrix so that its scaled 1-norm is :data:`TAYLOR_NORM`.
    """
    import casadi as ca

    num, den = list(terms.cl.h_num), _trim_sx(list(terms.cl.h_den))
    w0 = float(terms.omega0)
    aug, cc, dc = _augmented(num, den, w0)
    ref_num, ref_den = terms.reference_h()
    ref_aug = np.asarray(canonical_form(ref_num, ref_den[: len(den)], w0, 0.0)[0], float)
    norm = float(np.max(np.sum(np.abs(ref_aug), axis=0))) + 1.0 if ref_aug.size else 1.0
    n = len(den) - 1

    def step_matrix(h: float) -> Any:
        return expm_sx(aug * h, max(0, math.ceil(math.log2(max(norm * h / TAYLOR_NORM, 1.0)))))

    k, s = _split(times, knot_s)
    e = step_matrix(knot_s)
    phi, gam = e[:n, :n], e[:n, n]
    x = ca.SX(n, 1)
    states = []
    for _ in range(int(k.max()) + 1 if k.size else 1):
        states.append(x)
        x = ca.mtimes(phi, x) + gam
    offsets = {float(si): step_matrix(float(si)) for si in np.unique(s) if si > 0}
    ys = []
    for ki, si in zip(k, s):
        xs = states[ki] if si == 0 else ca.mtimes(offsets[float(si)][:n, :n], states[ki]) + offsets[float(si)][:n, n]
        ys.append(ca.dot(cc, xs) + dc if n else ca.SX(dc))
    return ca.vertcat(*ys), num[0] / den[0]


def step_row(gi: int, con: Constraint, terms: Any, grids: Mapping[str, np.ndarray], acc: Any, r: Any) -> tuple[Any, float, float, Any]:
    """A step constraint's rows on its time grid: ``(expr, lower, upper, probe)`` as the frequency rows give them.

    Overshoot: ``(y/y_ss)/c - 1 <= -m``; settling: ``(y/y_ss - 1)/c`` in
    ``[-1 + m, 1 - m]`` (``m`` is ``TOLERANCES.step_margin``); rise, exact at its one
    time: ``(y/y_ss)/c - 1 >= grid_strict``.
    """
    import casadi as ca

    strict = TOLERANCES.grid_strict
    inner = max(strict, TOLERANCES.step_margin)  # the sub-grid's inter-sample excess (see Tolerances)
    y, yss = terms.step(np.asarray(grids[con.name], float), con.knot_s)
    ratio = y / yss
    c = acc.cpar[gi]
    if con.kind is ConstraintKind.STEP_OVERSHOOT:
        return ratio / c - 1.0, -ca.inf, -inner, ratio
    if con.kind is ConstraintKind.STEP_SETTLING:
        return (ratio - 1.0) / c, -1.0 + inner, 1.0 - inner, ratio
    return ratio / c - 1.0, strict, ca.inf, ratio
