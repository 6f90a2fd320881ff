"""The sampled loop's NLP terms: its fractions at grid frequencies, with symbolic controller coefficients."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ....analysis.fractions import loop_fractions
from ....analysis.sampled import SampledLoop
from ....analysis.series import hold as _hold
from ....exact.discrete import binomial_substitute, cayley_delta
from ....exact.poly import routh_column
from ....model.implementation import DiscreteLaw, SampledOps
from ....model.zoh import discrete_char_poly, zoh_plant_delta
from ....units import TWO_PI
from ...constraints import Constraint, sampled_quantities
from ...formulation import Resolved
from .terms import Terms


class CPair:
    """A complex value (or vector) as a pair of real CasADi expressions: CasADi has no complex numbers."""

    __slots__ = ("re", "im")

    def __init__(self, re: Any, im: Any) -> None:
        self.re, self.im = re, im

    @staticmethod
    def of(x: Any) -> CPair:
        if isinstance(x, CPair):
            return x
        import casadi as ca

        arr = np.asarray(x)
        if np.iscomplexobj(arr):
            return CPair(ca.DM(arr.real), ca.DM(arr.imag))
        if isinstance(x, (int, float, np.floating, np.integer)) or arr.dtype.kind in "fi":
            return CPair(x if arr.ndim == 0 else ca.DM(arr), 0.0)
        return CPair(x, 0.0)  # a real symbol

    def __add__(self, o: Any) -> CPair:
        o = CPair.of(o)
        return CPair(self.re + o.re, self.im + o.im)

    __radd__ = __add__

    def __neg__(self) -> CPair:
        return CPair(-self.re, -self.im)

    def __sub__(self, o: Any) -> CPair:
        return self + (-CPair.of(o))

    def __rsub__(self, o: Any) -> CPair:
        return CPair.of(o) - self

    def __mul__(self, o: Any) -> CPair:
        o = CPair.of(o)
        return CPair(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    __rmul__ = __mul__

    def conj(self) -> CPair:
        return CPair(self.re, -self.im)


class SampledTerms(Terms):
    """The sampled loop's terms: its fractions at numeric grid frequencies, with symbolic controller coefficients.

    Every polynomial is written in ``w = z - 1`` (the same delta basis as
    the analysis), and its values at all grid points are one product of a
    numeric Vandermonde matrix with the symbolic coefficient vector.
    """

    exact_hessian = False

    def __init__(self, r: Resolved, flat: Mapping[str, Any]) -> None:
        ctrl = r.controller
        g = ctrl.nest(flat)
        self.r = r
        self.sensors = ctrl.sensors
        self.scen = []
        for sc in r.scenarios:
            p = sc.problem
            impl = p.implementation
            ops = SampledOps(impl, delta=True)  # built in w = z - 1: no cancellation near z = 1
            law = DiscreteLaw.from_paths(ctrl.blocks(p.law_plant, g, ops), ops.T, impl.delay_samples)
            a, nd, nq = zoh_plant_delta(p.plant, impl.period_s)
            polys = {"L": law.den, **law.nums, "A": a, "Nd": nd, "Nq": nq}
            self.scen.append((p, law, polys, (a, nd, nq)))
        self._ref = SampledLoop(ctrl, r.problem, r.tracking_gains or r.reference_gains)
        # the reference design's Z, for the impedance excess (its own loop: an add-on's budgets come from the inner loop)
        excess = any(c.uses_reference_z for c in r.constraints)
        self._zref = SampledLoop(ctrl, r.problem, r.reference_gains) if excess else None
        self.period = r.problem.implementation.period_s
        self.deg = max(len(v) for _, _, polys, _ in self.scen for v in polys.values())

    def point_data(self, hz: np.ndarray) -> np.ndarray:
        """Each frequency's data as a row: w, the hold, the powers of z - 1, z^n per scenario, the reference's H
        (and the reference design's Z, with an impedance excess).

        Numeric for fixed grid points, or stored in NLP parameters (grid slots):
        everything that depends on the frequency but not on the gains.
        """
        w = TWO_PI * np.asarray(hz, float)
        th = w * self.period
        zm1 = -2 * np.sin(th / 2) ** 2 + 1j * np.sin(th)
        hold = _hold(th)
        cols = [w, hold.real, hold.imag]
        powers = np.stack([zm1**k for k in range(self.deg)], axis=1)
        cols += [powers.real[:, k] for k in range(self.deg)] + [powers.imag[:, k] for k in range(self.deg)]
        for _, law, _, _ in self.scen:
            zn = np.exp(1j * th * law.delay_samples)
            cols += [zn.real, zn.imag]
        rn, rd = self._ref.fractions(w)["H"]
        cols += [rn.real, rn.imag, rd.real, rd.imag]
        if self._zref is not None:
            zn, zd = self._zref.fractions(w)["Z"]
            cols += [zn.real, zn.imag, zd.real, zd.imag]
        return np.stack(cols, axis=1)

    def _fractions(self, idx: int, X: Any, keys: Sequence[str]) -> dict[str, tuple[CPair, CPair]]:
        import casadi as ca

        p, law, polys, _ = self.scen[idx]
        d = self.deg
        vr, vi = X[:, 3:3 + d], X[:, 3 + d:3 + 2 * d]

        def ev(name: str) -> CPair:
            cs = polys[name]
            vec = ca.vertcat(*[ca.SX(c) if not isinstance(c, ca.SX) else c for c in cs])
            n = len(cs)
            return CPair(ca.mtimes(vr[:, :n], vec), ca.mtimes(vi[:, :n], vec))

        hold = CPair(X[:, 1], X[:, 2])
        c0 = 3 + 2 * d + 2 * idx
        zn = CPair(X[:, c0], X[:, c0 + 1])
        s = CPair(0.0, X[:, 0])
        sensors = [k[2:] for k in keys if k.startswith("T:")]
        outs = [k for k in keys if not k.startswith("T:")]
        return loop_fractions(ev, s, hold, zn, p.plant, sensors, outs)

    def _quantities(self, idx: int, X: Any, tracking: bool) -> dict[str, Any]:
        import casadi as ca

        keys = ("H", "Z", *[f"T:{s}" for s in self.sensors])
        fr = self._fractions(idx, X, keys)
        dc = self._fractions(idx, ca.DM(self.point_data(np.zeros(1))), ("H",))["H"]
        ref = None
        if tracking:
            c0 = 3 + 2 * self.deg + 2 * len(self.scen)
            ref = {"H": (CPair(X[:, c0], X[:, c0 + 1]), CPair(X[:, c0 + 2], X[:, c0 + 3]))}
            if self._zref is not None:
                ref["Z"] = (CPair(X[:, c0 + 4], X[:, c0 + 5]), CPair(X[:, c0 + 6], X[:, c0 + 7]))
        return sampled_quantities(fr, (dc[0].re, dc[1].re), CPair.conj, ref)

    def step(self, times: np.ndarray, knot_s: float) -> tuple[Any, Any]:
        """The nominal sampled loop's step (its knots are the samples, whatever ``knot_s`` says)."""
        from .step_terms import step_response

        return step_response(self, times)

    def blocks(self, con: Constraint) -> int:
        return len(self.scen) if con.every_scenario else 1

    def at(self, con: Constraint, X: Any) -> tuple[Any, Any, Any]:
        import casadi as ca

        idx = range(len(self.scen)) if con.every_scenario else [0]
        out: tuple[list[Any], list[Any], list[Any]] = ([], [], [])
        for i in idx:
            q = self._quantities(i, X, isinstance(con.extra_a, str))
            a, b = con.quantities(q)
            for lst, v in zip(out, (a.re, b.re, q["zn2"].re)):
                lst.append(v)
        return tuple(ca.vertcat(*lst) for lst in out)  # type: ignore[return-value]

    def limit_at_zero(self, con: Constraint) -> Any | None:
        """The ratio just above w = 0 (1e-6 of the target bandwidth), where a quantity of the band may vanish.

        The fractions are entire and well conditioned there, so the ratio of two
        quantities that both vanish at DC (the tracking error of a loop with
        exact integral action) is its limit to about 1e-9.
        """
        import casadi as ca

        a, b, _ = self.at(con, ca.DM(self.point_data(np.array([1e-6 * self.r.omega0 / TWO_PI]))))
        return ca.vertcat(a / b)

    def stability(self) -> list[Any]:
        """Routh columns of the Cayley-mapped characteristic polynomials, in every scenario, scaled and monic.

        The Cayley map sends the closed-loop poles near ``z = 1`` to ``w ~ sT/2``: the
        polynomial in w is rescaled by ``w0 = omega0 T / 2`` so that its roots are O(1)
        and the Routh entries of a stable loop are not vanishingly small.
        """
        out: list[Any] = []
        delta = self.r.stability_delta
        for p, law, _, (a, nd, nq) in self.scen:
            k = p.plant.stiffness
            char = discrete_char_poly(law, (a, nd, nq), k, delta=True)
            if delta > 0:  # roots inside |z| < 1 - delta: the polynomial of z' = z / (1 - delta), w = (1 - delta) w' - delta
                char = binomial_substitute(char, [-delta, 1 - delta], [1])
            w0 = self.r.omega0 * p.implementation.period_s / 2
            w = [c * w0**i for i, c in enumerate(cayley_delta(char))]
            monic = [c / w[-1] for c in w]
            out += routh_column(monic)[1:]
        return out

    def impedance_db(self, hz: np.ndarray) -> Any:
        """20 log10 |Z| at ``hz``, a vector (nominal scenario)."""
        import casadi as ca

        q = self._quantities(0, ca.DM(self.point_data(hz)), False)
        return 10.0 * ca.log10(q["zn2"].re / q["zd2"].re)

    def mean_asd2(self, sensor: str, sigma: float, hz: np.ndarray, wt: np.ndarray) -> Any:
        """Weighted mean of a sensor's noise PSD at ``hz``."""
        import casadi as ca

        q = self._quantities(0, ca.DM(self.point_data(hz)), False)
        return ca.dot(ca.DM(wt), q[f"t2_{sensor}"].re / q["td2"].re * sigma * sigma)
