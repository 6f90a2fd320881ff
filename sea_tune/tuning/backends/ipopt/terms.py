"""The NLP's terms: each constraint's quantities on CasADi symbols, behind one interface for both models.

The builder (:mod:`.nlp`) asks a :class:`Terms` for a constraint's ``(a, b,
|Z|^2)`` at grid points, for the stability rows and for the objective, and
never which model it is on: :func:`~.nlp.terms_for` picks the kind once. The
ideal loop's :class:`PolyTerms` are here, the sampled loop's in :mod:`.sampled_terms`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ....exact.poly import peval, routh_column
from ....model.controllers import closed_loop_polys
from ....units import TWO_PI
from ...constraints import Constraint, x_polys
from ...formulation import Resolved


class Terms(ABC):
    """A model's constraint quantities on symbolic gains, evaluated at the data of grid frequencies."""

    #: IPOPT's exact Hessian pays (False: it costs more to build than its iterations save)
    exact_hessian: bool

    @abstractmethod
    def point_data(self, hz: np.ndarray) -> np.ndarray:
        """Each frequency's data (Hz) as a row: what the terms need of it that does not depend on the gains."""

    @abstractmethod
    def at(self, con: Constraint, X: Any) -> tuple[Any, Any, Any]:
        """``(a, b, |Z|^2)`` of ``con`` at the rows ``X`` of :meth:`point_data` (numeric or symbolic)."""

    @abstractmethod
    def limit_at_zero(self, con: Constraint) -> Any | None:
        """``con``'s ratio ``a/b`` as w -> 0, where both may vanish; None if there is no such row to add."""

    @abstractmethod
    def stability(self) -> list[Any]:
        """Expressions that are all positive exactly when the loop is stable (in every scenario)."""

    @abstractmethod
    def impedance_db(self, hz: np.ndarray) -> Any:
        """20 log10 |Z| at ``hz``, a vector (the nominal loop)."""

    def objective(self, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of 20 log10 |Z| at ``hz`` (weights ``wt``)."""
        import casadi as ca

        return ca.dot(ca.DM(wt), self.impedance_db(hz))

    @abstractmethod
    def mean_asd2(self, sensor: str, sigma: float, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of a sensor's noise PSD at ``hz``."""

    def blocks(self, con: Constraint) -> int:
        """How many blocks of rows ``con`` has per grid point: one per scenario it is evaluated in."""
        return 1

    @abstractmethod
    def step(self, times: np.ndarray, knot_s: float) -> tuple[Any, Any]:
        """``(y, y_ss)``: the nominal loop's torque at ``times`` (s) after a unit step of ``tau_d``, and its final
        value, on knots ``knot_s`` apart (:mod:`.step_terms`)."""


def _limit_at_zero(a: Sequence[Any], b: Sequence[Any]) -> Any | None:
    """``lim_{x->0} a(x)/b(x)`` when both start at the same power of x, else None."""
    import casadi as ca

    def first(p: Sequence[Any]) -> int | None:
        return next((i for i, c in enumerate(p) if not ca.SX(c).is_zero()), None)

    ia, ib = first(a), first(b)
    if ia is None or ib is None or ia != ib:
        return None
    return a[ia] / b[ib]


class PolyTerms(Terms):
    """The ideal loop's terms: polynomials in ``xhat = (w/w0)^2``, evaluated at grid parameters."""

    exact_hessian = True

    def __init__(self, r: Resolved, flat: Mapping[str, Any]) -> None:
        plant, ctrl = r.problem.plant, r.controller
        law = ctrl.law(plant, ctrl.nest(flat))
        self.r = r
        # the step rows' matrix exponentials make the exact Hessian dearer to build than its iterations save
        self.exact_hessian = not any(c.timed for c in r.constraints)
        self.cl = closed_loop_polys(law, plant.inertia, plant.damping, plant.stiffness)
        self.xp = x_polys(self.cl, ctrl.sensors)
        self.omega0 = r.omega0
        s0 = r.omega0 * r.omega0
        self.scale = lambda p: [c * s0**i for i, c in enumerate(p)]  # noqa: E731  x = s0 * xhat
        self.xps = {k: self.scale(p) for k, p in self.xp.items()}

    def xhat(self, hz: Any) -> np.ndarray:
        return ((TWO_PI * np.asarray(hz, float)) / self.omega0) ** 2

    def point_data(self, hz: np.ndarray) -> np.ndarray:
        """Each frequency's data as a row: ``xhat = (w/w0)^2``."""
        return self.xhat(hz)[:, None]

    def at(self, con: Constraint, xh: Any) -> tuple[Any, Any, Any]:
        a, b = (self.scale(p) for p in con.polys(self.xp, as_float=True))
        return peval(a, xh), peval(b, xh), peval(self.xps["zn2"], xh)

    def limit_at_zero(self, con: Constraint) -> Any | None:
        """The limit w -> 0 from the first structurally non-zero coefficients (a grid point near 0 loses it to rounding)."""
        a, b = (self.scale(p) for p in con.polys(self.xp, as_float=True))
        return _limit_at_zero(a, b)

    def stability(self) -> list[Any]:
        """Routh column of the monic, frequency-normalised characteristic polynomial."""
        char = [c * self.omega0**i for i, c in enumerate(self.cl.char)]
        monic = [c / char[-1] for c in char]
        return routh_column(monic)[1:]

    def reference_h(self) -> tuple[list[float], list[float]]:
        """The reference design's ``(h_num, h_den)``, floats: it scales the step recursion's matrix exponentials."""
        plant, ctrl = self.r.problem.plant, self.r.controller
        law = ctrl.law(plant, ctrl.nest(self.r.reference_gains.as_dict()))
        cl = closed_loop_polys(law, plant.inertia, plant.damping, plant.stiffness)
        return [float(c) for c in cl.h_num], [float(c) for c in cl.h_den]

    def step(self, times: np.ndarray, knot_s: float) -> tuple[Any, Any]:
        from .step_terms import ideal_step_response

        return ideal_step_response(self, times, knot_s)

    def impedance_db(self, hz: np.ndarray) -> Any:
        """20 log10 |Z| at ``hz``, a vector."""
        import casadi as ca

        xo = ca.DM(self.xhat(hz))
        return 10.0 * ca.log10(peval(self.xps["zn2"], xo) / peval(self.xps["zd2"], xo))

    def mean_asd2(self, sensor: str, sigma: float, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of a sensor's noise PSD at ``hz``."""
        import casadi as ca

        xg = ca.DM(self.xhat(hz))
        return ca.dot(ca.DM(wt), peval(self.xps[f"t2_{sensor}"], xg) / peval(self.xps["zd2"], xg) * sigma * sigma)
